//! CI's share of the readers' fuzzing campaign (docs/fuzzing.md; the full campaign is
//! `tools/fuzz.sh`, cargo-fuzz): seeded random mutations of small valid inputs, each handed to
//! its reader, which must answer `Ok` or `Err` and never panic.

use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use crate::frames::{lzf_compress, lzf_decompress, read_frame, write_grey16, write_pcd};
use crate::frames::{FrameFile, PcdData};

/// xorshift64*: a fixed sequence per seed, no dependency.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// Numbers a header field should never be trusted with.
const HUGE: [&str; 8] = [
    "0",
    "-1",
    "4294967296",
    "18446744073709551615",
    "99999999999999999999999",
    "16385",
    "nan",
    "1e308",
];

/// One to three of: bit flips, a byte set to an edge value, a truncation, a splice from
/// `other`, inserted or deleted bytes, a 4-byte word set to an edge value, and a decimal number
/// of a text header replaced by one of [`HUGE`].
fn mutate(rng: &mut Rng, seed: &[u8], other: &[u8]) -> Vec<u8> {
    let mut b = seed.to_vec();
    for _ in 0..1 + rng.below(3) {
        let n = b.len();
        match rng.below(8) {
            0 if n > 0 => {
                for _ in 0..1 + rng.below(8) {
                    let i = rng.below(n);
                    b[i] ^= 1 << rng.below(8);
                }
            }
            1 if n > 0 => {
                let i = rng.below(n);
                b[i] = [0, 0xff, 0x7f, 0x80, b' ', b'\n'][rng.below(6)];
            }
            2 => b.truncate(rng.below(n + 1)),
            3 if !other.is_empty() => {
                let (from, at) = (rng.below(other.len()), rng.below(n + 1));
                let len = rng.below(other.len() - from + 1).min(256);
                b.splice(
                    at..(at + len).min(n),
                    other[from..from + len].iter().copied(),
                );
            }
            4 => {
                let at = rng.below(n + 1);
                let len = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
                b.splice(at..at, bytes);
            }
            5 if n > 0 => {
                let at = rng.below(n);
                b.drain(at..(at + 1 + rng.below(64)).min(n));
            }
            6 if n >= 4 => {
                let at = rng.below(n - 3);
                let w: u32 = [u32::MAX, 0x7fff_ffff, 0x8000_0000, 0, 0x0001_0000][rng.below(5)];
                b[at..at + 4].copy_from_slice(&w.to_le_bytes());
            }
            _ => {
                // The k-th run of ASCII digits in the first KiB (the text headers) made huge.
                let head = &b[..n.min(1024)];
                let runs: Vec<(usize, usize)> = digit_runs(head);
                if !runs.is_empty() {
                    let (s, e) = runs[rng.below(runs.len())];
                    let v = HUGE[rng.below(HUGE.len())];
                    b.splice(s..e, v.bytes());
                }
            }
        }
    }
    b
}

fn digit_runs(b: &[u8]) -> Vec<(usize, usize)> {
    let mut runs = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i].is_ascii_digit() {
            let s = i;
            while i < b.len() && b[i].is_ascii_digit() {
                i += 1;
            }
            runs.push((s, i));
        } else {
            i += 1;
        }
    }
    runs
}

/// Opens `bytes` as the frame file `path` and reads its frames (at most 4), as
/// `fcn predict` would; a read frame has its claimed size.
fn read_all(path: &Path, bytes: &[u8]) {
    std::fs::write(path, bytes).unwrap();
    if let Ok(f) = FrameFile::open(path) {
        for i in 0..f.len().min(4) {
            if let Ok(fr) = f.read(i) {
                assert_eq!(fr.depth.len(), f.width() * f.height());
            }
        }
    }
}

/// A small organised cloud: 16×12 points on a slanted plane, with a hole.
fn plane(w: usize, h: usize) -> Vec<[f32; 3]> {
    (0..w * h)
        .map(|i| {
            let (u, v) = ((i % w) as f32, (i / w) as f32);
            if (3..6).contains(&(i % w)) && (2..4).contains(&(i / w)) {
                [f32::NAN; 3]
            } else {
                let z = 2.0 + 0.05 * u;
                [(u - 7.5) * z / 20.0, (v - 5.5) * z / 21.0, z]
            }
        })
        .collect()
}

/// `w`×`h` points of a real frame's window, back through its intrinsics.
fn real_window(
    f: &crate::frames::DepthFrame,
    u0: usize,
    v0: usize,
    w: usize,
    h: usize,
) -> Vec<[f32; 3]> {
    let k = f.intrinsics.expect("the real cloud's intrinsics");
    let mut xyz = Vec::new();
    for v in v0..v0 + h {
        for u in u0..u0 + w {
            let z = f.depth[v * f.width + u] as f64;
            xyz.push(if z > 0.0 {
                [
                    ((u as f64 - k.cx) * z / k.fx) as f32,
                    ((v as f64 - k.cy) * z / k.fy) as f32,
                    z as f32,
                ]
            } else {
                [f32::NAN; 3]
            });
        }
    }
    xyz
}

/// Runs `cases` mutants of `seeds` (round robin) through `check`; a panic fails the test,
/// naming the seed and case and leaving the mutant's bytes in `keep` for a regression test.
fn campaign(name: &str, seeds: &[Vec<u8>], cases: usize, keep: &Path, check: &dyn Fn(&[u8])) {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15 ^ name.len() as u64);
    for case in 0..cases {
        let s = case % seeds.len();
        let other = &seeds[(s + 1) % seeds.len()];
        let bytes = mutate(&mut rng, &seeds[s], other);
        if catch_unwind(AssertUnwindSafe(|| check(&bytes))).is_err() {
            let out = keep.join(format!("{name}-case{case}.bin"));
            std::fs::write(&out, &bytes).unwrap();
            panic!(
                "{name}: mutant {case} of seed {s} made the reader panic; its bytes: {}",
                out.display()
            );
        }
    }
}

/// Fixed counts of seeded mutants through each of the dataset crate's readers: PCD in its three
/// layouts (mutants of a generated cloud and of a window of ../shared/real/five_people.pcd),
/// LZF streams, 16-bit PNG (generated and a rooms-dev window) and HDF5 files of the contract
/// (in child processes, [`hdf5_mutants`]). Costs about 22 s (50 s under load) on the 2-core
/// development machine (test profile); the counts, not a clock, bound it, so every run does the
/// same cases.
#[test]
fn no_mutated_frame_file_makes_a_reader_panic() {
    let dir = tempfile::tempdir().unwrap();
    let keep = std::env::temp_dir();
    let real_cloud = read_frame(&crate::test_util::shared_real("five_people.pcd")).unwrap();
    let real_png = read_frame(&crate::test_util::shared_real("rooms-dev/png16/0000.png")).unwrap();

    let clouds = [
        (plane(16, 12), 16, 12),
        (real_window(&real_cloud, 300, 200, 12, 8), 12, 8),
    ];
    for layout in [PcdData::Ascii, PcdData::Binary, PcdData::BinaryCompressed] {
        let seeds: Vec<Vec<u8>> = clouds
            .iter()
            .map(|(xyz, w, h)| {
                let p = dir.path().join("seed.pcd");
                write_pcd(&p, xyz, *w, *h, layout).unwrap();
                std::fs::read(&p).unwrap()
            })
            .collect();
        let p = dir.path().join("case.pcd");
        campaign(&format!("pcd-{layout:?}"), &seeds, 10_000, &keep, &|b| {
            read_all(&p, b)
        });
    }

    let raw: Vec<Vec<u8>> = clouds
        .iter()
        .map(|(xyz, _, _)| xyz.iter().flatten().flat_map(|v| v.to_le_bytes()).collect())
        .collect();
    let streams: Vec<Vec<u8>> = raw
        .iter()
        .map(|r| {
            let mut s = (r.len() as u32).to_le_bytes().to_vec();
            s.extend(lzf_compress(r));
            s
        })
        .collect();
    campaign("lzf", &streams, 100_000, &keep, &|b| {
        if b.len() >= 4 {
            let n = (u32::from_le_bytes(b[..4].try_into().unwrap()) as usize).min(1 << 20);
            if let Some(out) = lzf_decompress(&b[4..], n) {
                assert_eq!(out.len(), n);
            }
        }
        assert_eq!(
            lzf_decompress(&lzf_compress(b), b.len()).as_deref(),
            Some(b)
        );
    });

    let mm = |d: &[f32]| {
        d.iter()
            .map(|z| (z * 1000.0).round() as u16)
            .collect::<Vec<u16>>()
    };
    let window: Vec<f32> = (0..12 * 16)
        .map(|i| real_png.depth[(200 + i / 16) * real_png.width + 200 + i % 16])
        .collect();
    let pngs: Vec<Vec<u8>> = [
        mm(&plane(16, 12).iter().map(|p| p[2]).collect::<Vec<_>>()),
        mm(&window),
    ]
    .iter()
    .map(|v| {
        let p = dir.path().join("seed.png");
        write_grey16(&p, v, 16, 12).unwrap();
        std::fs::read(&p).unwrap()
    })
    .collect();
    let p = dir.path().join("case.png");
    campaign("png", &pngs, 20_000, &keep, &|b| read_all(&p, b));

    let h5: Vec<Vec<u8>> = [(1, 8, 6), (2, 4, 3)]
        .iter()
        .map(|&(n, w, h)| {
            let p = dir.path().join("seed.h5");
            crate::test_util::write_file(&p, n, w, h).unwrap();
            std::fs::read(&p).unwrap()
        })
        .collect();
    hdf5_mutants(&h5, 2_000, dir.path());
}

/// HDF5 mutants run in a child process (this test binary, [`hdf5_mutants_child`]): libhdf5
/// 1.10 segfaults or loops on some corrupt files (in `H5HG_read`, reading a variable-length
/// string attribute through a damaged global heap; docs/fuzzing.md), which no Rust code can
/// catch. A panic fails the test; a child killed by a signal, or stopped after 2 s on one
/// case, is counted and reported, and the next child goes on from the case after it.
fn hdf5_mutants(seeds: &[Vec<u8>], cases: usize, dir: &Path) {
    let mut rng = Rng(0x51_7cc1_b727_220a);
    let cases_dir = dir.join("h5-cases");
    std::fs::create_dir_all(&cases_dir).unwrap();
    for case in 0..cases {
        let s = case % seeds.len();
        let b = mutate(&mut rng, &seeds[s], &seeds[(s + 1) % seeds.len()]);
        std::fs::write(cases_dir.join(format!("{case}.bin")), b).unwrap();
    }
    let exe = std::env::current_exe().unwrap();
    let progress = dir.join("h5-progress");
    let (mut next, mut killed) = (0, Vec::new());
    while next < cases {
        let mut child = std::process::Command::new(&exe)
            .args([
                "mutation::hdf5_mutants_child",
                "--exact",
                "--nocapture",
                "--test-threads=1",
            ])
            .env("DEPTHSEG_MUTATION_CASES", &cases_dir)
            .env("DEPTHSEG_MUTATION_RANGE", format!("{next} {cases}"))
            .stdout(std::fs::File::create(&progress).unwrap())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let last = || {
            std::fs::read_to_string(&progress)
                .unwrap_or_default()
                .lines()
                .filter_map(|l| l.strip_prefix("case "))
                .filter_map(|n| n.trim().parse::<usize>().ok())
                .next_back()
        };
        // A case that takes 2 s is a hang (libhdf5 loops on some damaged global heaps).
        let (mut seen, mut since) = (last(), std::time::Instant::now());
        let status = loop {
            if let Some(st) = child.try_wait().unwrap() {
                break Some(st);
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
            let now = last();
            if now != seen {
                (seen, since) = (now, std::time::Instant::now());
            } else if since.elapsed().as_secs() >= 2 {
                child.kill().unwrap();
                child.wait().unwrap();
                break None;
            }
        };
        let n = last();
        use std::os::unix::process::ExitStatusExt;
        match (status, n) {
            (Some(st), _) if st.success() => break,
            (None, Some(n)) => {
                killed.push((n, "hang"));
                next = n + 1;
            }
            (Some(st), Some(n)) if st.signal().is_some() => {
                killed.push((n, "signal"));
                next = n + 1;
            }
            _ => {
                let mut err = String::new();
                use std::io::Read;
                child
                    .stderr
                    .take()
                    .unwrap()
                    .read_to_string(&mut err)
                    .unwrap();
                panic!(
                    "HDF5 mutant {n:?} failed the reader (cases kept in {}):\n{err}",
                    cases_dir.display()
                )
            }
        }
    }
    if !killed.is_empty() {
        // Reported, not a failure: libhdf5's own crashes and hangs (see above).
        eprintln!(
            "libhdf5 crashed or hung on {} of {cases} HDF5 mutants (case, how): {killed:?}",
            killed.len()
        );
    }
}

/// The child of [`hdf5_mutants`]: without its environment, it does nothing.
#[test]
fn hdf5_mutants_child() {
    let (Some(dir), Some(range)) = (
        std::env::var_os("DEPTHSEG_MUTATION_CASES"),
        std::env::var("DEPTHSEG_MUTATION_RANGE").ok(),
    ) else {
        return;
    };
    let [from, to]: [usize; 2] = range
        .split(' ')
        .map(|n| n.parse().unwrap())
        .collect::<Vec<_>>()
        .try_into()
        .unwrap();
    let dir = Path::new(&dir);
    let scratch = tempfile::tempdir().unwrap();
    let p = scratch.path().join("case.h5");
    use std::io::Write;
    for case in from..to {
        let b = std::fs::read(dir.join(format!("{case}.bin"))).unwrap();
        println!("case {case}");
        std::io::stdout().flush().unwrap();
        read_all(&p, &b);
    }
}
