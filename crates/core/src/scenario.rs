//! The simulated world of one vehicle, in process: truth motion, GPS and EGI (SPEC §3), the LoS front end and a [`Tracker`], stepped one pilot block at a time.
//! Experiments, tests and benchmarks drive the tracker through this, so they all run
//! the same code as the live service.
use crate::array::Beam;
use crate::frames::ArrayFrame;
use crate::frontend::geometry::{LinkGeometry, Precoder};
use crate::frontend::sim::SimFrontEnd;
use crate::motion::{MotionParams, TruthMotion, TruthState};
use crate::sensors::{EgiParams, EgiSample, EgiSensor, GpsParams, GpsSensor};
use crate::tracker::{BlockReport, Tracker, TrackerError, TrackerParams};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The world's parameters (defaults: the paper's settings, SPEC §7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct WorldParams {
    pub motion: MotionParams,
    pub gps: GpsParams,
    pub egi: EgiParams,
    /// Per-element SNR of the pilots (dB).
    pub snr_db: f64,
    /// Pilot period T_p (s).
    pub pilot_period_s: f64,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            motion: MotionParams::default(),
            gps: GpsParams::default(),
            egi: EgiParams::default(),
            snr_db: 10.0,
            pilot_period_s: 0.01,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    #[error("invalid world parameters: {0}")]
    Params(String),
    #[error(transparent)]
    Tracker(#[from] TrackerError),
    #[error(transparent)]
    Scheme(#[from] crate::schemes::UnknownScheme),
    #[error("scheme setting {0}")]
    Setting(#[from] crate::schemes::SettingError),
}

/// The truth and the tracker's decision for one block.
#[derive(Debug, Clone)]
pub struct BlockRecord {
    pub truth: TruthState,
    /// True (u, v) and departure cosine u_a.
    pub uv_true: [f64; 2],
    pub u_a: f64,
    pub u_a_hat: f64,
    pub report: BlockReport,
    /// Achieved normalised gain and SE of the data beam (SPEC §6), and the
    /// SE on the air time the block's pilots leave.
    pub gain: f64,
    pub se: f64,
    pub se_eff: f64,
}

impl BlockRecord {
    /// Angle error (û − u, v̂ − v).
    pub fn err(&self) -> [f64; 2] {
        [self.report.uv[0] - self.uv_true[0], self.report.uv[1] - self.uv_true[1]]
    }
}

pub struct Scenario {
    pub world: WorldParams,
    motion: TruthMotion,
    gps: GpsSensor,
    egi: EgiSensor,
    pub fe: SimFrontEnd,
    pub tracker: Tracker,
    frame: ArrayFrame,
    rng: ChaCha8Rng,
    k: u64,
    last_egi: Option<EgiSample>,
    /// Drop GPS fixes inside these windows [t0, t1) (outage tests).
    pub gps_outages: Vec<(f64, f64)>,
}

impl Scenario {
    /// A world with a random start (SPEC §7) and a tracker running `scheme`.
    pub fn new(world: WorldParams, tracker: TrackerParams, scheme: &str, seed: u64) -> Result<Self, ScenarioError> {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let motion = TruthMotion::new(world.motion, &mut rng).map_err(|e| ScenarioError::Params(e.to_string()))?;
        Self::with_motion(world, tracker, scheme, motion, rng)
    }

    /// A world starting from a given truth state.
    pub fn from_state(world: WorldParams, tracker: TrackerParams, scheme: &str, state: TruthState, seed: u64) -> Result<Self, ScenarioError> {
        let rng = ChaCha8Rng::seed_from_u64(seed);
        let motion = TruthMotion::from_state(world.motion, state).map_err(|e| ScenarioError::Params(e.to_string()))?;
        Self::with_motion(world, tracker, scheme, motion, rng)
    }

    fn with_motion(world: WorldParams, tp: TrackerParams, scheme: &str, motion: TruthMotion, mut rng: ChaCha8Rng) -> Result<Self, ScenarioError> {
        tp.scheme.check(&tp.upa)?;
        // The pilots share the world's block period with the data.
        let tp = TrackerParams { pilot_period_s: world.pilot_period_s, ..tp };
        let gps = GpsSensor::new(world.gps).map_err(|e| ScenarioError::Params(e.to_string()))?;
        let egi = EgiSensor::new(world.egi).map_err(|e| ScenarioError::Params(e.to_string()))?;
        use rand::RngExt;
        let fe_seed: u64 = rng.random();
        let fe = SimFrontEnd::new(tp.upa, tp.nu, world.snr_db, fe_seed);
        let frame = tp.mount.frame();
        let tracker = Tracker::new(tp, scheme)?;
        Ok(Scenario { world, motion, gps, egi, fe, tracker, frame, rng, k: 0, last_egi: None, gps_outages: Vec::new() })
    }

    /// The current truth.
    pub fn truth(&self) -> &TruthState {
        self.motion.state()
    }

    /// Run the next block: advance the truth one T_p (the first block runs at
    /// t = 0), deliver the sensor samples that fell due, set the front end's
    /// truth and run the tracker.
    pub fn step(&mut self) -> Result<BlockRecord, ScenarioError> {
        self.step_with(|tracker, t, fe| tracker.run_block(t, fe))
    }

    /// As [`Scenario::step`], with the caller running the block (the bench
    /// wraps the front end in a timer); the world logic exists once, here.
    pub fn step_with(
        &mut self,
        run: impl FnOnce(&mut Tracker, f64, &mut SimFrontEnd) -> Result<BlockReport, TrackerError>,
    ) -> Result<BlockRecord, ScenarioError> {
        let tp = self.world.pilot_period_s;
        if self.k > 0 {
            self.motion.step(tp, &mut self.rng);
        }
        self.k += 1;
        let truth = *self.motion.state();
        let t = truth.t;
        if self.gps.schedule().is_due(t) && !self.gps_outages.iter().any(|&(a, b)| t >= a && t < b) {
            let fix = self.gps.measure(&truth, &mut self.rng);
            self.tracker.on_fix(fix);
        }
        if self.egi.schedule().is_due(t) || self.last_egi.is_none() {
            self.last_egi = Some(self.egi.measure(&truth, &mut self.rng));
            let e = self.last_egi.as_ref().map(|e| (e.t, [e.roll, e.pitch, e.yaw]));
            if let Some((te, rpy)) = e {
                self.tracker.on_attitude(te, rpy);
            }
        }
        // The UAV's precoder uses its own EGI (position and attitude).
        let precoder = match &self.last_egi {
            Some(e) => Precoder::Egi { pos_enu: e.pos_enu, attitude: e.attitude() },
            None => Precoder::Aligned,
        };
        let g = LinkGeometry::from_truth(&self.frame, &truth.pos_enu, &truth.attitude(), precoder)
            .ok_or_else(|| ScenarioError::Params("UAV at the array".into()))?;
        let (u, v, u_a, u_a_hat) = (g.u, g.v, g.u_a, g.u_a_hat);
        self.fe.begin_block(t, u, v, u_a, u_a_hat);
        let report = run(&mut self.tracker, t, &mut self.fe)?;
        let beam: Beam = report.data_beam;
        let (gain, se) = self.fe.evaluate(&beam).unwrap_or((f64::NAN, f64::NAN));
        let se_eff = crate::airtime::effective_se(se, report.overhead);
        Ok(BlockRecord { truth, uv_true: [u, v], u_a, u_a_hat, report, gain, se, se_eff })
    }
}
