//! `fcn train --online --set NAME [--size WxH]`: the set the generator draws from, at the
//! training resolution.

use fcn::train;
use raycast_gen::scene::sets::SetDef;

/// The online settings of `fcn train --online --set NAME [--size WxH]`.
pub fn online_settings(
    name: &str,
    size: Option<&str>,
    seed: u64,
    epoch_size: usize,
    validation_size: usize,
) -> anyhow::Result<fcn::online::OnlineSettings> {
    let toml = name.ends_with(".toml").then(|| std::path::Path::new(name));
    let mut set = SetDef::resolve(name, toml, None, None, None).map_err(|e| match e {
        raycast_gen::Error::Invalid(why) => fcn::Error::Invalid(why),
        e => fcn::Error::Invalid(e.to_string()),
    })?;
    let (w, h) = match size {
        Some(s) => s
            .split_once(['x', '×'])
            .and_then(|(w, h)| Some((w.trim().parse().ok()?, h.trim().parse().ok()?)))
            .filter(|&(w, h): &(usize, usize)| w > 0 && h > 0)
            .ok_or_else(|| {
                fcn::Error::Invalid(format!("--size {s}: expected WxH, e.g. 160x120"))
            })?,
        None => {
            let k = (1.0 / train::default_scale(set.camera.width)).round() as usize;
            (set.camera.width / k, set.camera.height / k)
        }
    };
    set.camera = set.camera.resized(w, h);
    Ok(fcn::online::OnlineSettings {
        set_name: name.to_string(),
        set,
        seed,
        epoch_size,
        validation_size,
    })
}
