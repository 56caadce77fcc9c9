//! The simulated world of one vehicle, in process: truth motion, GPS and EGI (SPEC §3), the LoS front end and a [`Tracker`], stepped one pilot block at a time.
//! Experiments, tests and benchmarks drive the tracker through this, so they all run
//! the same code as the live service.
use crate::array::Beam;
use crate::frontend::geometry::Precoder;
use crate::frontend::sim::SimFrontEnd;
use crate::impairments::{ImpairedTelemetry, Manoeuvres};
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
    /// How the world departs from the tracker's model (SPEC §9; default
    /// `ideal`). The world applies them; the tracker never sees them.
    pub impairments: crate::impairments::Impairments,
}

impl Default for WorldParams {
    fn default() -> Self {
        WorldParams {
            motion: MotionParams::default(),
            gps: GpsParams::default(),
            egi: EgiParams::default(),
            snr_db: 10.0,
            pilot_period_s: 0.01,
            impairments: crate::impairments::Impairments::default(),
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
    /// True (u, v) and departure cosine u_a. With a site or mount error,
    /// (u, v) is in the PHYSICAL array frame (where the beam must point),
    /// so `err()` includes what the installation errors cost the tracker.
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
    rng: ChaCha8Rng,
    k: u64,
    last_egi: Option<EgiSample>,
    /// Drop GPS fixes inside these windows [t0, t1) (outage tests).
    pub gps_outages: Vec<(f64, f64)>,
    /// The impaired telemetry path and manoeuvres (SPEC §9), when the
    /// world has them; `None` keeps the ideal path (and its random draws).
    telemetry: Option<ImpairedTelemetry>,
    manoeuvres: Option<Manoeuvres>,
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
        let (imp, h) = (&world.impairments, world.motion.gs_array_height_m);
        let fe = SimFrontEnd::with_impairments(tp.upa, tp.nu, world.snr_db, fe_seed, imp, tp.mount, h).map_err(|e| ScenarioError::Params(e.to_string()))?;
        let tracker = Tracker::new(tp, scheme)?;
        let imp = &world.impairments;
        imp.check().map_err(|e| ScenarioError::Params(e.to_string()))?;
        let telemetry = imp.touches_gps().then(|| ImpairedTelemetry::new(world.gps, imp, 0));
        let manoeuvres = Manoeuvres::new(imp, 0);
        Ok(Scenario { world, motion, gps, egi, fe, tracker, rng, k: 0, last_egi: None, gps_outages: Vec::new(), telemetry, manoeuvres })
    }

    /// The current truth.
    pub fn truth(&self) -> &TruthState {
        self.motion.state()
    }

    /// One block of truth motion, with the world's manoeuvres if it has them.
    fn advance_truth(&mut self, tp: f64) {
        match &mut self.manoeuvres {
            None => self.motion.step(tp, &mut self.rng),
            Some(m) => {
                let p = *self.motion.params();
                let (rate, speed) = m.steer(self.motion.state().t, 0.0, 0.0, p.mean_speed_kmh / 3.6, &p);
                self.motion.step_steered(tp, rate * tp, speed, &mut self.rng);
            }
        }
    }

    /// The fixes due at this block: sampled now and given to the tracker
    /// (ideal), or sampled with the world's errors and given when they
    /// arrive, stamped as the GS stamps them.
    fn deliver_fixes(&mut self, truth: &TruthState) {
        let t = truth.t;
        let due = self.gps.schedule().is_due(t) && !self.gps_outages.iter().any(|&(a, b)| t >= a && t < b);
        match &mut self.telemetry {
            None => {
                if due {
                    let fix = self.gps.measure(truth, &mut self.rng);
                    self.tracker.on_fix(fix);
                }
            }
            Some(tel) => {
                if due {
                    tel.sample(truth, &mut self.rng);
                }
                for fix in tel.arrived(t) {
                    self.tracker.on_fix(fix);
                }
            }
        }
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
        // A delayed first fix: the world flies on untracked until it arrives
        // (a GS has no beam before its first fix), at most 10 s.
        let mut waited = 0;
        loop {
            if self.k > 0 {
                self.advance_truth(tp);
            }
            self.k += 1;
            let truth = *self.motion.state();
            self.deliver_fixes(&truth);
            waited += 1;
            if self.telemetry.is_none() || self.tracker.last_fix().is_some() || waited as f64 * tp > 10.0 {
                break;
            }
        }
        let truth = *self.motion.state();
        let t = truth.t;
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
        // Through the physical installation when the RF path is impaired.
        let g = self.fe.begin_block_truth(t, &truth.pos_enu, &truth.attitude(), precoder)
            .ok_or_else(|| ScenarioError::Params("UAV at the array".into()))?;
        let (u, v, u_a, u_a_hat) = (g.u, g.v, g.u_a, g.u_a_hat);
        let report = run(&mut self.tracker, t, &mut self.fe)?;
        let beam: Beam = report.data_beam;
        let (gain, se) = self.fe.evaluate(&beam).unwrap_or((f64::NAN, f64::NAN));
        let se_eff = crate::airtime::effective_se(se, report.overhead);
        Ok(BlockRecord { truth, uv_true: [u, v], u_a, u_a_hat, report, gain, se, se_eff })
    }
}
