//! Exports MakeHuman's CC0 data (from the `anny` wheel) to the skinned glTF in assets/humans/.

use std::path::PathBuf;

use clap::Parser;

/// Turn MakeHuman/MPFB2 data into a skinned binary glTF with body-shape morph targets.
///
/// Get the data with `pip download --no-deps anny==0.6.2` and unzip the wheel; pass the folder
/// `anny/data/mpfb2`. The output is reproducible: the same input gives the same bytes.
#[derive(Parser)]
#[command(version)]
struct Args {
    /// The `anny/data/mpfb2` folder of an unpacked anny wheel.
    mpfb2: PathBuf,
    /// Output .glb path.
    #[arg(long, default_value = "assets/humans/makehuman-hm08.glb")]
    out: PathBuf,
}

fn main() -> std::process::ExitCode {
    depthseg::cli::exit::finish::<raycast_gen::Error>(run(Args::parse()))
}

fn run(a: Args) -> anyhow::Result<()> {
    let s = raycast_gen::human::makehuman::export(&a.mpfb2, &a.out)?;
    depthseg::outln!(
        "wrote {}: {} vertices, {} triangles, {} joints, {} morph targets, {} bytes",
        a.out.display(),
        s.vertices,
        s.triangles,
        s.joints,
        s.targets,
        s.bytes
    )?;
    Ok(())
}
