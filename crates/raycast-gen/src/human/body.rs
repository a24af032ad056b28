//! One random body per sample: shape, pose within the joint limits, self-intersection rejection,
//! skinning. Everything is drawn from the caller's seeded generator.

use glam::Vec3;
use rand::Rng;

use super::collide::{Collision, HullCandidates, Proxies, DEFAULT_SHRINK};
use super::limits::Limits;
use super::model::HumanModel;
use super::shape::{self, Phenotype, Shaped, AGE_CHILD};
use super::skeleton::{forward, skin, Pose, Posed};
use crate::error::{Error, Result};

/// Which pose a body takes.
#[derive(Debug, Clone)]
pub enum PoseChoice {
    /// Drawn within the joint limits, re-drawn until free of self-intersection.
    Random,
    /// This pose (a T-pose, the rest pose, or one loaded from a file).
    Given(Pose),
}

impl PoseChoice {
    /// "random", "t-pose", "rest", or the path of an MPFB pose JSON file.
    pub fn parse(model: &HumanModel, s: &str) -> Result<Self> {
        Ok(match s {
            "random" => PoseChoice::Random,
            "t-pose" => PoseChoice::Given(Pose::t_pose(model)?),
            "rest" => PoseChoice::Given(Pose::rest(model)),
            file => PoseChoice::Given(Pose::load(model, std::path::Path::new(file))?),
        })
    }
}

/// A posed, shaped, skinned body in its own (rest) frame.
#[derive(Debug, Clone)]
pub struct PosedBody {
    pub phenotype: Phenotype,
    pub pose: Pose,
    pub posed: Posed,
    pub vertices: Vec<Vec3>,
    /// Poses drawn until one passed the self-intersection check (1 = the first).
    pub tries: usize,
}

/// Draws bodies for one model.
pub struct BodySampler<'m> {
    pub model: &'m HumanModel,
    pub limits: Limits,
    /// Everyday standing poses, for sets with a `standing_share` (arms hang lower than
    /// `limits` lets them, whose −20° keeps sets 1–4 as they were).
    pub standing: Limits,
    pub shrink: f32,
    pub max_tries: usize,
    /// Hull vertex candidates of the model, shared with the clutter test.
    pub hulls: HullCandidates,
    top: Vec<usize>,
    bottom: Vec<usize>,
}

/// Stature a body should have: children 1.0–1.4 m, adults by gender around 1.63 m (women) and
/// 1.77 m (men), σ 7 cm, kept within 1.5–1.95 m.
fn target_stature(p: &Phenotype, rng: &mut impl Rng) -> f32 {
    if p.age < 0.5 {
        let t = ((p.age - AGE_CHILD) / (0.5 - AGE_CHILD)).clamp(0.0, 1.0);
        return 1.0 + 0.3 * t + 0.1 * rng.random::<f32>();
    }
    let mean = 1.63 + 0.14 * p.gender;
    // Sum of uniforms: bell-shaped without a distribution crate; σ ≈ 0.07 m.
    let n: f32 = (0..4).map(|_| rng.random::<f32>() - 0.5).sum::<f32>() * 0.121;
    (mean + n).clamp(1.5, 1.95)
}

impl<'m> BodySampler<'m> {
    pub fn new(model: &'m HumanModel) -> Self {
        // Extreme vertices for a cheap stature estimate (top of head, soles).
        let mut by_y: Vec<usize> = (0..model.positions.len()).collect();
        by_y.sort_by(|&a, &b| model.positions[a].y.total_cmp(&model.positions[b].y));
        let bottom = by_y[..32.min(by_y.len())].to_vec();
        let top = by_y[by_y.len().saturating_sub(32)..].to_vec();
        Self {
            model,
            limits: Limits::game_engine(model),
            standing: Limits::standing(model),
            shrink: DEFAULT_SHRINK,
            max_tries: 200,
            hulls: HullCandidates::new(model),
            top,
            bottom,
        }
    }

    fn stature_of(&self, weights: &[f32]) -> f32 {
        let y = |v: usize| {
            let mut p = self.model.positions[v];
            for (t, &w) in self.model.targets.iter().zip(weights) {
                if w != 0.0 {
                    p += t.deltas[v] * w;
                }
            }
            p.y
        };
        let hi = self
            .top
            .iter()
            .map(|&v| y(v))
            .fold(f32::NEG_INFINITY, f32::max);
        let lo = self
            .bottom
            .iter()
            .map(|&v| y(v))
            .fold(f32::INFINITY, f32::min);
        hi - lo
    }

    /// A random phenotype whose height slider is solved for a plausible stature.
    pub fn sample_phenotype(&self, rng: &mut impl Rng) -> Phenotype {
        let mut p = Phenotype::sample(rng);
        let want = target_stature(&p, rng);
        // Stature is piecewise linear in the height slider (two morph segments).
        let at = |h: f32| {
            let mut q = p;
            q.height = h;
            self.stature_of(&q.target_weights(self.model))
        };
        let (s0, s1, s2) = (at(0.0), at(0.5), at(1.0));
        p.height = if want <= s1 {
            if s1 > s0 {
                (0.5 * (want - s0) / (s1 - s0)).clamp(0.0, 0.5)
            } else {
                0.5
            }
        } else if s2 > s1 {
            (0.5 + 0.5 * (want - s1) / (s2 - s1)).clamp(0.5, 1.0)
        } else {
            0.5
        };
        p
    }

    /// Shapes, poses and skins one body, re-drawing the pose until it is free of
    /// self-intersection.
    pub fn sample(&self, rng: &mut impl Rng, index: u64) -> Result<PosedBody> {
        self.sample_within(rng, index, &self.limits)
    }

    /// [`Self::sample`] with poses drawn within `limits` (e.g. [`Self::standing`]).
    pub fn sample_within(
        &self,
        rng: &mut impl Rng,
        index: u64,
        limits: &Limits,
    ) -> Result<PosedBody> {
        let phenotype = self.sample_phenotype(rng);
        let shaped = shape::apply(self.model, &phenotype.target_weights(self.model));
        let proxies = Proxies::build(self.model, &shaped, self.shrink, &self.hulls);
        for tries in 1..=self.max_tries {
            let pose = limits.sample(rng);
            let posed = forward(self.model, &shaped, &pose);
            if proxies.first_collision(&posed).is_none() {
                let vertices = skin(self.model, &shaped, &posed);
                return Ok(PosedBody {
                    phenotype,
                    pose,
                    posed,
                    vertices,
                    tries,
                });
            }
        }
        Err(Error::NoValidPose {
            index,
            tries: self.max_tries,
        })
    }

    /// A body with a drawn shape and the chosen pose: drawn (as [`Self::sample`]) or given,
    /// in which case it must be free of self-intersection on the drawn shape.
    pub fn sample_with(
        &self,
        rng: &mut impl Rng,
        index: u64,
        choice: &PoseChoice,
    ) -> Result<PosedBody> {
        let pose = match choice {
            PoseChoice::Random => return self.sample(rng, index),
            PoseChoice::Given(p) => p,
        };
        let phenotype = self.sample_phenotype(rng);
        let shaped = shape::apply(self.model, &phenotype.target_weights(self.model));
        let posed = self.check(&shaped, pose).map_err(|c| {
            Error::Invalid(format!(
                "the pose is self-intersecting on body {index}: {} through {}",
                c.a, c.b
            ))
        })?;
        let vertices = skin(self.model, &shaped, &posed);
        Ok(PosedBody {
            phenotype,
            pose: pose.clone(),
            posed,
            vertices,
            tries: 1,
        })
    }

    /// Checks a given pose on a given shape; `Err` names the colliding regions.
    pub fn check(&self, shaped: &Shaped, pose: &Pose) -> std::result::Result<Posed, Collision> {
        let proxies = Proxies::build(self.model, shaped, self.shrink, &self.hulls);
        let posed = forward(self.model, shaped, pose);
        match proxies.first_collision(&posed) {
            Some(c) => Err(c),
            None => Ok(posed),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// Support-point proxies decide every drawn pose as parry's convex hulls of the same
    /// points did, rejections and the pair named alike.
    #[test]
    fn support_point_proxies_decide_poses_as_convex_hulls_did() {
        let model = HumanModel::default_human().unwrap();
        let s = BodySampler::new(&model);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        let (mut rejected, mut n) = (0, 0);
        for _ in 0..30 {
            let weights = s.sample_phenotype(&mut rng).target_weights(&model);
            let shaped = shape::apply(&model, &weights);
            let proxies = Proxies::build(&model, &shaped, s.shrink, &s.hulls);
            for _ in 0..20 {
                let posed = forward(&model, &shaped, &s.limits.sample(&mut rng));
                let ours = proxies.first_collision(&posed);
                let hulls = proxies
                    .first_collision_with(&posed, super::super::collide::convex_hulls_intersect);
                assert_eq!(ours, hulls, "pose {n}");
                rejected += ours.is_some() as usize;
                n += 1;
            }
        }
        assert!(
            rejected > 30 && rejected < n - 30,
            "{rejected} of {n} rejected"
        );
    }
}
