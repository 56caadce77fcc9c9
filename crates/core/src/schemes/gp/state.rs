//! The GP schemes' cross-block state: the fitted model (buffers reused), warm-start hyperparameters, and the per-block fit on the measured grid.
use super::profile;
use super::settings::{GpBackend, GpFit, GpTarget};
use crate::schemes::context::BlockContext;
use crate::schemes::scheme::argmax;
use crate::array::CandidateSet;
use crate::frontend::{FrontEnd, FrontEndError};
use crate::gpr::{DenseGp, FitReport, GprError, Hyper, LatticeGp, MeanMode, Posterior};

/// A fitted GP the ascent can climb and extend with measured iterates.
pub trait AscentGp: Posterior {
    /// Add one training point with the current hyperparameters.
    fn add_point(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError>;
}

impl AscentGp for LatticeGp {
    fn add_point(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        self.append(x, y)
    }
}

impl AscentGp for DenseGp {
    fn add_point(&mut self, x: [f64; 2], y: f64) -> Result<(), GprError> {
        self.append(x, y)
    }
}

enum Model {
    Lattice(Box<LatticeGp>),
    Dense(Box<DenseGp>),
}

impl Model {
    fn as_ascent(&mut self) -> &mut dyn AscentGp {
        match self {
            Model::Lattice(m) => m.as_mut(),
            Model::Dense(m) => m.as_mut(),
        }
    }
}

/// Cross-block GP state: the fitted model (its buffers are reused) and the
/// hyperparameters to warm-start from.
pub struct GpState {
    fit: GpFit,
    model: Option<Model>,
    /// Where the next fit starts: the last fit's hyperparameters; `None` =
    /// from `init` (scaled to the array, [`BlockContext::scale_hyper`]).
    hyper: Option<Hyper>,
    /// The starting point for the reference array.
    init: Hyper,
    /// Grid points of the dense backend (reused buffer).
    points: Vec<[f64; 2]>,
    /// Blocks where the GP fit failed and the scheme fell back to the
    /// strongest measured beam.
    pub fit_failures: u64,
}

/// The lattice measurements of one block.
pub struct GridData {
    /// The grid as measured (nominal steering directions).
    pub cs: CandidateSet,
    /// Where each grid abscissa's realised beam points, per axis
    /// ([`CandidateSet::effective_axes`]): the GP's training inputs, so the
    /// GP models the shifters' rounding (equal to `cs.us`/`cs.vs` on the
    /// lattice).
    pub inputs: [Vec<f64>; 2],
    /// Normalised magnitudes (max = 1), u-major like the candidate set.
    pub y: Vec<f64>,
    /// What the GP is fitted to, and the fitted values `target.of(y)`.
    pub target: GpTarget,
    pub targets: Vec<f64>,
    /// Normalisation: absolute = normalised × scale.
    pub scale: f64,
    /// Index of the strongest beam.
    pub best: usize,
}

impl GridData {
    /// Training input i (u-major, like the candidate set).
    pub fn point(&self, i: usize) -> [f64; 2] {
        let nv = self.inputs[1].len();
        [self.inputs[0][i / nv], self.inputs[1][i % nv]]
    }

    /// All training inputs, u-major.
    pub fn points(&self) -> impl Iterator<Item = [f64; 2]> + '_ {
        self.inputs[0].iter().flat_map(move |&u| self.inputs[1].iter().map(move |&v| [u, v]))
    }

    /// The strongest beam's input: where the ascent starts.
    pub fn best_point(&self) -> [f64; 2] {
        self.point(self.best)
    }
}

impl GpState {
    /// Default fitting ([`GpFit::default`]: lattice backend).
    pub fn new(init: Hyper) -> Self {
        Self::with_fit(init, GpFit::default())
    }

    pub fn with_fit(init: Hyper, fit: GpFit) -> Self {
        GpState { fit, model: None, hyper: None, init, points: Vec::new(), fit_failures: 0 }
    }

    pub fn fit_params(&self) -> GpFit {
        self.fit
    }

    pub fn reset(&mut self) {
        self.hyper = None;
        self.model = None;
    }

    /// The last fit's hyperparameters (the reference-array start before any fit).
    pub fn hyper(&self) -> Hyper {
        self.hyper.unwrap_or(self.init)
    }

    /// Measure D_s and normalise.
    pub fn measure_grid(ctx: &BlockContext, fe: &mut dyn FrontEnd) -> Result<GridData, FrontEndError> {
        let cs = ctx.candidate_set();
        let t0 = profile::now();
        let m = fe.measure(&cs.beams())?;
        profile::add(t0, |p, ns| p.measure_ns += ns);
        let (best, ymax) = argmax(&m.magnitudes);
        let scale = if ymax > 0.0 { ymax } else { 1.0 };
        let y: Vec<f64> = m.magnitudes.iter().map(|v| v / scale).collect();
        let target = ctx.params.gp_target;
        let targets = y.iter().map(|&v| target.of(v)).collect();
        let (ue, ve) = cs.effective_axes(&ctx.upa);
        Ok(GridData { cs, inputs: [ue, ve], y, target, targets, scale, best })
    }

    /// Fit the GP to the grid with ML hyperparameters, warm-started.
    /// `None` if the fit failed (counted; the caller falls back).
    pub fn fit(&mut self, ctx: &BlockContext, g: &GridData) -> Option<&mut dyn AscentGp> {
        let t0 = profile::now();
        let bounds = ctx.scale_bounds(ctx.params.gp_bounds);
        let opts = self.fit.optim_options();
        let start = bounds.clamp(&self.hyper.unwrap_or_else(|| ctx.scale_hyper(self.init)));
        let result: Result<FitReport, GprError> = match self.fit.backend {
            GpBackend::Lattice => match self.model.as_mut() {
                Some(Model::Lattice(m)) => m.reoptimise(&g.inputs[0], &g.inputs[1], &g.targets, start, &bounds, &opts),
                _ => LatticeGp::optimise(&g.inputs[0], &g.inputs[1], &g.targets, MeanMode::SampleMean, start, &bounds, &opts).map(|(m, r)| {
                    self.model = Some(Model::Lattice(Box::new(m)));
                    r
                }),
            },
            GpBackend::Dense => {
                self.points.clear();
                self.points.extend(g.points());
                DenseGp::optimise(&self.points, &g.targets, MeanMode::SampleMean, start, &bounds, &opts).map(|(m, r)| {
                    self.model = Some(Model::Dense(Box::new(m)));
                    r
                })
            }
        };
        profile::add(t0, |p, ns| {
            p.fit_ns += ns;
            p.fits += 1;
            if let Ok(r) = &result {
                p.fit_evals += r.evaluations as u64;
            }
        });
        match result {
            Ok(r) => {
                self.hyper = Some(r.hyper);
                self.model.as_mut().map(Model::as_ascent)
            }
            Err(_) => {
                // Counted here; the caller falls back to the strongest beam.
                self.fit_failures += 1;
                self.model = None;
                self.hyper = None;
                None
            }
        }
    }
}
