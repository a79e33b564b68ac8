//! A training state as bytes and back, bit for bit (no files here: the
//! binaries write the bytes). Layout: the magic `relief-surfel-ckpt-1`, the
//! width of [`Real`] in bytes, then little-endian counts and arrays.

use crate::adam::AdamState;
use crate::densify::DensifyStats;
use crate::scene::{SceneGrad, SurfelScene, SH_COEFFS};
use crate::train::TrainState;
use crate::Real;

const MAGIC: &[u8] = b"relief-surfel-ckpt-1";

struct Writer(Vec<u8>);
impl Writer {
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn real(&mut self, v: Real) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn reals<'a>(&mut self, v: impl IntoIterator<Item = &'a Real>) {
        for &x in v {
            self.real(x);
        }
    }
}

struct Reader<'a>(&'a [u8]);
impl Reader<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        if self.0.len() < n {
            return Err("checkpoint is truncated".into());
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Ok(a)
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(
            self.take(8)?.try_into().expect("8 bytes"),
        ))
    }
    fn real(&mut self) -> Result<Real, String> {
        const W: usize = std::mem::size_of::<Real>();
        Ok(Real::from_le_bytes(
            self.take(W)?.try_into().expect("width"),
        ))
    }
    fn count(&mut self, limit: usize) -> Result<usize, String> {
        let n = self.u64()?;
        if n as usize > limit {
            return Err(format!(
                "checkpoint claims {n} entries, more than its size allows"
            ));
        }
        Ok(n as usize)
    }
}

fn write_grad(w: &mut Writer, g: &SceneGrad) {
    w.reals(g.positions.iter().flatten());
    w.reals(g.log_scales.iter().flatten());
    w.reals(g.rotations.iter().flatten());
    w.reals(g.opacity_logits.iter());
    w.reals(g.sh.iter().flatten().flatten());
}

fn read_grad(r: &mut Reader, n: usize) -> Result<SceneGrad, String> {
    let mut g = SceneGrad::zeros(n);
    for v in g.positions.iter_mut().flatten() {
        *v = r.real()?;
    }
    for v in g.log_scales.iter_mut().flatten() {
        *v = r.real()?;
    }
    for v in g.rotations.iter_mut().flatten() {
        *v = r.real()?;
    }
    for v in g.opacity_logits.iter_mut() {
        *v = r.real()?;
    }
    for v in g.sh.iter_mut().flatten().flatten() {
        *v = r.real()?;
    }
    Ok(g)
}

impl TrainState {
    /// The state as bytes ([`TrainState::from_bytes`] gives it back).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut w = Writer(Vec::new());
        w.0.extend_from_slice(MAGIC);
        w.u64(std::mem::size_of::<Real>() as u64);
        w.u64(self.iteration as u64);
        w.u64(self.rng_state);
        w.real(self.extent);
        w.u64(self.adam.step);
        let s = &self.scene;
        w.u64(s.len() as u64);
        let g = SceneGrad {
            positions: s.positions.clone(),
            log_scales: s.log_scales.clone(),
            rotations: s.rotations.clone(),
            opacity_logits: s.opacity_logits.clone(),
            sh: s.sh.clone(),
        };
        write_grad(&mut w, &g);
        write_grad(&mut w, &self.adam.m);
        write_grad(&mut w, &self.adam.v);
        w.reals(self.stats.grad_sum.iter());
        for &c in &self.stats.seen {
            w.u64(c as u64);
        }
        w.reals(self.stats.max_radius_px.iter());
        w.u64(self.view_stack.len() as u64);
        for &v in &self.view_stack {
            w.u64(v as u64);
        }
        w.0
    }

    /// Reads [`TrainState::to_bytes`]'s bytes.
    ///
    /// # Errors
    /// A description of the problem: not a checkpoint, written by a build
    /// with another scalar width, truncated, or with trailing bytes.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, String> {
        let mut r = Reader(bytes);
        if r.take(MAGIC.len()).ok() != Some(MAGIC) {
            return Err("not a relief surfel checkpoint".into());
        }
        let width = r.u64()?;
        if width as usize != std::mem::size_of::<Real>() {
            return Err(format!(
                "checkpoint holds {width}-byte numbers, this build uses {}",
                std::mem::size_of::<Real>()
            ));
        }
        let iteration = r.u64()? as usize;
        let rng_state = r.u64()?;
        let extent = r.real()?;
        let step = r.u64()?;
        let per = (3 + 2 + 4 + 1 + 3 * SH_COEFFS) * std::mem::size_of::<Real>();
        let n = r.count(bytes.len() / per)?;
        let g = read_grad(&mut r, n)?;
        let scene = SurfelScene {
            positions: g.positions,
            log_scales: g.log_scales,
            rotations: g.rotations,
            opacity_logits: g.opacity_logits,
            sh: g.sh,
        };
        let m = read_grad(&mut r, n)?;
        let v = read_grad(&mut r, n)?;
        let mut stats = DensifyStats::new(n);
        for x in stats.grad_sum.iter_mut() {
            *x = r.real()?;
        }
        for x in stats.seen.iter_mut() {
            *x = r.u64()? as u32;
        }
        for x in stats.max_radius_px.iter_mut() {
            *x = r.real()?;
        }
        let k = r.count(bytes.len() / 8)?;
        let mut view_stack = Vec::with_capacity(k);
        for _ in 0..k {
            view_stack.push(r.u64()? as u32);
        }
        if !r.0.is_empty() {
            return Err(format!("checkpoint has {} bytes after its end", r.0.len()));
        }
        Ok(TrainState {
            scene,
            adam: AdamState { step, m, v },
            iteration,
            stats,
            view_stack,
            rng_state,
            extent,
        })
    }
}
