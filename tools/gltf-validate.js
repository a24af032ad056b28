// Runs the Khronos glTF Validator on one file; exits non-zero on any error.
// Usage: NODE_PATH=<dir with node_modules/gltf-validator> node tools/gltf-validate.js file.glb
const validator = require('gltf-validator');
const fs = require('fs');
const file = process.argv[2];
validator.validateBytes(new Uint8Array(fs.readFileSync(file)), { maxIssues: 50 }).then(
  (r) => {
    const i = r.issues;
    console.log(`gltf-validator ${r.validatorVersion}: ${file}: ${i.numErrors} errors, ${i.numWarnings} warnings, ${i.numInfos} infos, ${i.numHints} hints`);
    for (const m of i.messages) console.log(`  ${m.severity} ${m.code} ${m.pointer || ''}: ${m.message}`);
    process.exit(i.numErrors > 0 ? 1 : 0);
  },
  (e) => { console.error(`${file}: ${e}`); process.exit(2); }
);
