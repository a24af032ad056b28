//! Optimisers: Torch7's `optim.sgd` (the thesis' settings) and AdamW, with a linear warm-up.
//!
//! Torch7 SGD, per step t (0-based) and parameter x with gradient g:
//! `g += wd·x; v = g (t = 0) or mom·v + (1 - damp)·g; x -= lr / (1 + t·decay) · v`, where the
//! dampening `damp` defaults to the momentum (Torch7's default, unlike PyTorch's 0).

use std::collections::HashMap;
use std::path::Path;

use candle_core::{backprop::GradStore, Tensor, Var};
use candle_nn::VarMap;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Optimiser and its hyper-parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "lowercase")]
pub enum Optimiser {
    Sgd {
        lr: f64,
        lr_decay: f64,
        weight_decay: f64,
        momentum: f64,
        dampening: f64,
    },
    Adamw {
        lr: f64,
        beta1: f64,
        beta2: f64,
        eps: f64,
        weight_decay: f64,
    },
}

impl Optimiser {
    /// The optimiser called `name`: `sgd` ([`Optimiser::thesis`]) or `adamw`.
    pub fn named(name: &str) -> Result<Self> {
        match name {
            "sgd" => Ok(Self::thesis()),
            "adamw" => Ok(Self::adamw()),
            o => Err(Error::Invalid(format!(
                "--optimiser {o}: expected sgd or adamw"
            ))),
        }
    }

    /// §4.1: SGD, lr 0.1, lr decay 0.001, weight decay 1e-4, momentum 0.5 (Torch7 dampening).
    pub fn thesis() -> Self {
        Optimiser::Sgd {
            lr: 0.1,
            lr_decay: 1e-3,
            weight_decay: 1e-4,
            momentum: 0.5,
            dampening: 0.5,
        }
    }

    /// AdamW with PyTorch's defaults, lr 1e-3.
    pub fn adamw() -> Self {
        Optimiser::Adamw {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 1e-2,
        }
    }

    pub fn lr(&self) -> f64 {
        match self {
            Optimiser::Sgd { lr, .. } | Optimiser::Adamw { lr, .. } => *lr,
        }
    }

    /// One step of one f32 variable on the CPU, in a single pass over its elements (the tensor
    /// version above makes a dozen full-size temporaries per variable, a few percent of a
    /// training step). Same update, to f32 rounding; returns the new moments.
    fn host_step(
        &self,
        clr: f64,
        t: u64,
        var: &Var,
        g: &Tensor,
        m: Option<Tensor>,
        v: Option<Tensor>,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        use rayon::prelude::*;
        let host = |t: &Tensor| -> Result<Vec<f32>> { Ok(t.flatten_all()?.to_vec1::<f32>()?) };
        let (shape, dev) = (var.shape().clone(), var.device().clone());
        let (g, mut x) = (host(g)?, host(var.as_tensor())?);
        let fresh = m.is_none();
        let mut m = match m {
            Some(m) => host(&m)?,
            None => vec![0f32; x.len()],
        };
        const CHUNK: usize = 1 << 14;
        let tensor = |v: Vec<f32>| Tensor::from_vec(v, shape.clone(), &dev);
        match *self {
            Optimiser::Sgd {
                weight_decay,
                momentum,
                dampening,
                ..
            } => {
                let (wd, mom, damp, lr) = (
                    weight_decay as f32,
                    momentum as f32,
                    (1.0 - dampening) as f32,
                    clr as f32,
                );
                // Torch7: the first step's velocity is the gradient itself.
                let first = fresh || momentum == 0.0;
                x.par_chunks_mut(CHUNK)
                    .zip(m.par_chunks_mut(CHUNK))
                    .zip(g.par_chunks(CHUNK))
                    .for_each(|((x, m), g)| {
                        for ((x, m), &g) in x.iter_mut().zip(m).zip(g) {
                            let g = g + *x * wd;
                            let d = if first { g } else { *m * mom + g * damp };
                            *x -= d * lr;
                            *m = d;
                        }
                    });
                var.set(&tensor(x)?)?;
                Ok(((momentum != 0.0).then(|| tensor(m)).transpose()?, None))
            }
            Optimiser::Adamw {
                beta1,
                beta2,
                eps,
                weight_decay,
                ..
            } => {
                let mut v = match v {
                    Some(v) => host(&v)?,
                    None => vec![0f32; x.len()],
                };
                let (b1, b2, c1, c2) = (
                    beta1 as f32,
                    beta2 as f32,
                    (1.0 - beta1) as f32,
                    (1.0 - beta2) as f32,
                );
                let (h1, h2) = (
                    (1.0 / (1.0 - beta1.powi(t as i32))) as f32,
                    (1.0 / (1.0 - beta2.powi(t as i32))) as f32,
                );
                let (keep, lr, eps) = ((1.0 - clr * weight_decay) as f32, clr as f32, eps as f32);
                x.par_chunks_mut(CHUNK)
                    .zip(m.par_chunks_mut(CHUNK))
                    .zip(v.par_chunks_mut(CHUNK))
                    .zip(g.par_chunks(CHUNK))
                    .for_each(|(((x, m), v), g)| {
                        for (((x, m), v), &g) in x.iter_mut().zip(m).zip(v).zip(g) {
                            *m = *m * b1 + g * c1;
                            *v = *v * b2 + g * g * c2;
                            *x = *x * keep - (*m * h1) / ((*v * h2).sqrt() + eps) * lr;
                        }
                    });
                var.set(&tensor(x)?)?;
                Ok((Some(tensor(m)?), Some(tensor(v)?)))
            }
        }
    }

    pub fn with_lr(mut self, new: f64) -> Self {
        match &mut self {
            Optimiser::Sgd { lr, .. } | Optimiser::Adamw { lr, .. } => *lr = new,
        }
        self
    }
}

/// Optimiser state over a model's variables (sorted by name, so the order is reproducible).
pub struct State {
    pub optimiser: Optimiser,
    /// Linear warm-up: the learning rate is scaled by (t + 1) / warmup for t < warmup.
    pub warmup: u64,
    pub step: u64,
    vars: Vec<(String, Var)>,
    /// SGD: velocity; AdamW: first moment.
    m: Vec<Option<Tensor>>,
    /// AdamW: second moment.
    v: Vec<Option<Tensor>>,
}

impl State {
    pub fn new(optimiser: Optimiser, warmup: u64, vm: &VarMap) -> Self {
        let data = vm.data().lock().unwrap();
        let mut vars: Vec<(String, Var)> =
            data.iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        let n = vars.len();
        Self {
            optimiser,
            warmup,
            step: 0,
            vars,
            m: vec![None; n],
            v: vec![None; n],
        }
    }

    /// Learning rate of the current step (decay and warm-up applied).
    pub fn current_lr(&self) -> f64 {
        let t = self.step as f64;
        let warm = if self.warmup > 0 && self.step < self.warmup {
            (t + 1.0) / self.warmup as f64
        } else {
            1.0
        };
        match &self.optimiser {
            Optimiser::Sgd { lr, lr_decay, .. } => lr / (1.0 + t * lr_decay) * warm,
            Optimiser::Adamw { lr, .. } => lr * warm,
        }
    }

    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        let clr = self.current_lr();
        let t = self.step + 1;
        for (i, (_, var)) in self.vars.iter().enumerate() {
            let Some(g) = grads.get(var.as_tensor()) else {
                continue;
            };
            if var.device().is_cpu() && var.dtype() == candle_core::DType::F32 {
                let (m, v) = (self.m[i].take(), self.v[i].take());
                (self.m[i], self.v[i]) = self.optimiser.host_step(clr, t, var, g, m, v)?;
                continue;
            }
            match self.optimiser {
                Optimiser::Sgd {
                    weight_decay,
                    momentum,
                    dampening,
                    ..
                } => {
                    let g = if weight_decay != 0.0 {
                        (g + (var.as_tensor() * weight_decay)?)?
                    } else {
                        g.clone()
                    };
                    let d = match (&self.m[i], momentum != 0.0) {
                        (Some(prev), true) => ((prev * momentum)? + (g * (1.0 - dampening))?)?,
                        _ => g,
                    };
                    var.set(&(var.as_tensor() - (&d * clr)?)?)?;
                    if momentum != 0.0 {
                        self.m[i] = Some(d);
                    }
                }
                Optimiser::Adamw {
                    beta1,
                    beta2,
                    eps,
                    weight_decay,
                    ..
                } => {
                    let m = match &self.m[i] {
                        Some(m) => ((m * beta1)? + (g * (1.0 - beta1))?)?,
                        None => (g * (1.0 - beta1))?,
                    };
                    let g2 = g.sqr()?;
                    let v = match &self.v[i] {
                        Some(v) => ((v * beta2)? + (g2 * (1.0 - beta2))?)?,
                        None => (g2 * (1.0 - beta2))?,
                    };
                    let mhat = (&m / (1.0 - beta1.powi(t as i32)))?;
                    let vhat = (&v / (1.0 - beta2.powi(t as i32)))?;
                    let x = (var.as_tensor() * (1.0 - clr * weight_decay))?;
                    var.set(&(x - (mhat / (vhat.sqrt()? + eps)?)?.affine(clr, 0.0)?)?)?;
                    self.m[i] = Some(m);
                    self.v[i] = Some(v);
                }
            }
        }
        self.step += 1;
        Ok(())
    }

    /// Saves the moments (`m.<var>`, `v.<var>`) as safetensors at `path` (a checkpoint's
    /// staged file: [`crate::checkpoint::Checkpoint::save_with`] puts it in place).
    pub fn save(&self, path: &Path) -> Result<()> {
        let mut map = HashMap::new();
        for (i, (name, _)) in self.vars.iter().enumerate() {
            if let Some(m) = &self.m[i] {
                map.insert(format!("m.{name}"), m.clone());
            }
            if let Some(v) = &self.v[i] {
                map.insert(format!("v.{name}"), v.clone());
            }
        }
        crate::checkpoint::write_safetensors(path, &map)
    }

    /// Restores moments saved by [`State::save`] (absent file: fresh moments).
    pub fn load(&mut self, path: &Path, step: u64) -> Result<()> {
        self.step = step;
        if !path.exists() {
            return Ok(());
        }
        let dev = self
            .vars
            .first()
            .map(|v| v.1.device().clone())
            .unwrap_or(candle_core::Device::Cpu);
        let map = candle_core::safetensors::load(path, &dev).map_err(|e| Error::Checkpoint {
            path: path.into(),
            why: e.to_string(),
        })?;
        // A moment of another shape than its variable would be zipped with it short (part of
        // the variable left unchanged) and fail only when written back, as a tensor error.
        for (i, (name, var)) in self.vars.iter().enumerate() {
            for (kind, slot) in [("m", &mut self.m[i]), ("v", &mut self.v[i])] {
                let key = format!("{kind}.{name}");
                *slot = map.get(&key).cloned();
                if let Some(t) = slot {
                    if t.dtype() != var.dtype() || t.dims() != var.dims() {
                        return Err(Error::Checkpoint {
                            path: path.into(),
                            why: format!(
                                "optimiser moment '{key}' is {:?} {:?}; its variable is {:?} {:?}",
                                t.dtype(),
                                t.dims(),
                                var.dtype(),
                                var.dims()
                            ),
                        });
                    }
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use candle_core::{DType, Device};

    /// A map holding one variable "x" of `n` elements, all `v`.
    fn one_var(n: usize, v: f64) -> (VarMap, Tensor) {
        let vm = VarMap::new();
        let x = vm
            .get(n, "x", candle_nn::Init::Const(v), DType::F32, &Device::Cpu)
            .unwrap();
        (vm, x)
    }

    #[test]
    fn a_moment_of_another_shape_than_its_variable_is_refused() {
        let (vm, _) = one_var(5, 0.5);
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("optimiser.safetensors");
        let m = Tensor::zeros(7, DType::F32, &Device::Cpu).unwrap();
        candle_core::safetensors::save(&[("m.x".to_string(), m)].into_iter().collect(), &p)
            .unwrap();
        let mut s = State::new(Optimiser::thesis(), 0, &vm);
        match s.load(&p, 3) {
            Err(Error::Checkpoint { path, why }) => {
                assert_eq!(path, p);
                assert!(
                    why.contains("moment 'm.x' is F32 [7]; its variable is F32 [5]"),
                    "{why}"
                );
            }
            other => panic!("{:?}", other.err()),
        }
    }

    #[test]
    fn torch7_sgd_matches_hand_computation() {
        let (vm, x) = one_var(1, 1.0);
        let mut s = State::new(Optimiser::thesis(), 0, &vm);
        // loss = 3x: g = 3. Step 0: g' = 3 + 1e-4, v = g', x = 1 - 0.1 v.
        let g = (&x * 3.0).unwrap().sum_all().unwrap().backward().unwrap();
        s.step(&g).unwrap();
        let x1 = 1.0 - 0.1 * (3.0 + 1e-4);
        assert!((x.to_vec1::<f32>().unwrap()[0] as f64 - x1).abs() < 1e-6);
        // Step 1: lr 0.1 / 1.001, v = 0.5 v + 0.5 (3 + 1e-4 x1).
        let vm_ = vm.data().lock().unwrap()["x"].clone();
        let g = (vm_.as_tensor() * 3.0)
            .unwrap()
            .sum_all()
            .unwrap()
            .backward()
            .unwrap();
        s.step(&g).unwrap();
        let v = 0.5 * (3.0 + 1e-4) + 0.5 * (3.0 + 1e-4 * x1);
        let x2 = x1 - 0.1 / 1.001 * v;
        assert!((vm_.to_vec1::<f32>().unwrap()[0] as f64 - x2).abs() < 1e-6);
    }

    /// AdamW against a hand computation in f64 over three steps of a five-element variable
    /// (the CPU path updates in one pass; the formula is PyTorch's AdamW).
    #[test]
    fn adamw_matches_hand_computation() {
        let (vm, x) = one_var(5, 0.5);
        let opt = Optimiser::adamw().with_lr(0.01);
        let mut s = State::new(opt, 0, &vm);
        let c = [1.0f64, -2.0, 0.5, 3.0, -0.25];
        let (mut xr, mut m, mut v) = ([0.5f64; 5], [0f64; 5], [0f64; 5]);
        for t in 1..=3 {
            // loss = Σ c_j x_j²: g_j = 2 c_j x_j.
            let ct = Tensor::new(&[1.0f32, -2.0, 0.5, 3.0, -0.25], &Device::Cpu).unwrap();
            let g = (x.sqr().unwrap() * &ct)
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            s.step(&g).unwrap();
            for j in 0..5 {
                let g = 2.0 * c[j] * xr[j];
                m[j] = 0.9 * m[j] + 0.1 * g;
                v[j] = 0.999 * v[j] + 0.001 * g * g;
                let (mh, vh) = (
                    m[j] / (1.0 - 0.9f64.powi(t)),
                    v[j] / (1.0 - 0.999f64.powi(t)),
                );
                xr[j] = xr[j] * (1.0 - 0.01 * 0.01) - 0.01 * mh / (vh.sqrt() + 1e-8);
            }
        }
        let got = x.to_vec1::<f32>().unwrap();
        for j in 0..5 {
            assert!(
                (got[j] as f64 - xr[j]).abs() < 1e-6,
                "{j}: {} vs {}",
                got[j],
                xr[j]
            );
        }
    }
}
