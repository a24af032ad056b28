const v = require('gltf-validator'); const fs = require('fs');
const f = process.argv[2]; const data = new Uint8Array(fs.readFileSync(f));
v.validateBytes(data, {maxIssues: 50}).then(r => { console.log(JSON.stringify(r.issues, null, 1).slice(0, 6000)); process.exit(r.issues.numErrors > 0 ? 1 : 0); }, e => { console.error(e); process.exit(2); });
