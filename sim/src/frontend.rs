//! The front-end emulator process: serves the front-end datagram protocol (`uavbeam_station::frontend::protocol`) and computes every pilot with the library [`Emulator`] from the truth channel (`docs/truth-channel.md`).
//!
//! [`FrontendServer`] is sans-I/O: truth datagrams and requests go in with the
//! emulator-clock time they arrived (the measurement time), replies come out.
//! [`spawn_frontend`] / [`run_frontend`] are the thin tokio shell: one socket
//! for requests (each reply goes to the request's source) and one for truth.

use anyhow::Context;
use num_complex::Complex64;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::future::Future;
use std::net::SocketAddr;
use std::sync::{Arc, Mutex};
use std::time::Duration;
// The station's wall clock: one helper for every Unix timestamp.
use uavbeam_station::clock::unix_time_us;
use tokio::net::UdpSocket;
use tokio::sync::watch;
use tokio::task::JoinHandle;
use tokio::time::Instant;
use uavbeam_core::array::{Beam as ArrayBeam, Upa};
use uavbeam_core::channel::{db_to_linear, LosChannel};
use uavbeam_station::config::{Config, HostPort, Site};
use uavbeam_core::frames::ArrayMount;
use uavbeam_core::frontend::emulator::Emulator;
use uavbeam_station::frontend::protocol::{
    self, Body, DecodeError, ErrorCode, ErrorReply, MeasureReply, MeasureRequest, Packet, Phase,
    SteerAck, SteerRequest,
};
use uavbeam_core::geodesy::Geodetic;
use uavbeam_core::impairments::{Impairments, RfChannel};
use uavbeam_core::motion::MotionParams;
use uavbeam_station::frontend::truth_channel::{self, TruthItem};
use uavbeam_core::metrics::spectral_efficiency;

/// What the emulated front end is: the array, where it stands, the UAV array
/// size and the pilot SNR.
#[derive(Debug, Clone, PartialEq)]
pub struct FrontendParams {
    pub site: Site,
    pub mount: ArrayMount,
    pub upa: Upa,
    /// UAV ULA size N_u.
    pub nu: usize,
    /// Per-element SNR (SPEC §2).
    pub snr_db: f64,
    pub seed: u64,
    /// Truth older than this past its newest sample is not extrapolated
    /// (requests are then refused as `Busy`).
    pub max_extrapolation_s: f64,
    /// The array's element pattern (`[array] element_exponent`; nothing
    /// behind the plane): it scales the pilots and the achieved gain.
    pub fov: uavbeam_core::fov::FieldOfView,
    /// The world's departures from the GS's model (SPEC §9; default
    /// `ideal`): the RF ones shape every pilot and steer.
    pub impairments: Impairments,
    /// Height of the array element above the ground (m): where the ground
    /// bounce comes from (the vehicle simulator's `gs_array_height_m`).
    pub gs_array_height_m: f64,
}

impl Default for FrontendParams {
    fn default() -> Self {
        Self::from_config(&Config::default())
    }
}

impl FrontendParams {
    /// `[site]`, `[array]`, `[uav]` and the `[frontend]` emulator keys
    /// (`snr_db`, `seed`, `impairments`) of a GS config: the process emulates exactly the
    /// front end the GS's in-process simulator would.
    pub fn from_config(cfg: &Config) -> Self {
        Self {
            site: cfg.site,
            mount: ArrayMount {
                yaw_deg: cfg.array.yaw_deg,
                tilt_deg: cfg.array.tilt_deg,
            },
            upa: Upa::new(cfg.array.nx, cfg.array.ny),
            nu: cfg.uav.nu,
            snr_db: cfg.frontend.snr_db,
            seed: cfg.frontend.seed,
            max_extrapolation_s: 0.5,
            fov: cfg.tracker_params().fov,
            impairments: cfg.frontend.impairments.value.clone(),
            gs_array_height_m: MotionParams::default().gs_array_height_m,
        }
    }
}

/// Counters of the emulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize)]
pub struct FrontendStats {
    pub truth_datagrams: u64,
    pub sim_states: u64,
    /// SIM_STATE messages the emulator refused (bad fields, no position).
    pub sim_states_rejected: u64,
    pub ua_hats: u64,
    /// Truth-channel bytes that formed no valid MAVLink frame.
    pub truth_bad: u64,
    /// Other messages on the truth channel.
    pub truth_ignored: u64,
    pub requests: u64,
    pub measures: u64,
    pub steers: u64,
    /// Pilots measured (one per beam of every answered MeasureRequest).
    pub pilots: u64,
    pub err_malformed: u64,
    pub err_unsupported_version: u64,
    pub err_unknown_vehicle: u64,
    /// The vehicle is known but its truth is too old (answered `Busy`).
    pub err_no_truth: u64,
    pub err_internal: u64,
    /// Datagrams that are not requests (replies, errors): not answered.
    pub not_requests: u64,
}

/// For the log: what the counters mean, in one line.
impl std::fmt::Display for FrontendStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} truth datagrams ({} SIM_STATE, {} refused, {} UA_HAT, {} bad, {} other), {} requests ({} measure, {} steer, {} pilots), {} error replies",
            self.truth_datagrams, self.sim_states, self.sim_states_rejected, self.ua_hats, self.truth_bad, self.truth_ignored, self.requests, self.measures, self.steers, self.pilots, self.errors()
        )?;
        if self.errors() > 0 {
            write!(
                f,
                " (malformed {}, unsupported version {}, unknown vehicle {}, no truth {}, internal {})",
                self.err_malformed, self.err_unsupported_version, self.err_unknown_vehicle, self.err_no_truth, self.err_internal
            )?;
        }
        write!(f, ", {} not requests", self.not_requests)
    }
}

impl FrontendStats {
    /// Every error reply sent.
    pub fn errors(&self) -> u64 {
        self.err_malformed
            + self.err_unsupported_version
            + self.err_unknown_vehicle
            + self.err_no_truth
            + self.err_internal
    }
}

/// The sans-I/O emulator server (see the module docs).
pub struct FrontendServer {
    emu: Emulator,
    params: FrontendParams,
    /// For explicit phase codes, which the library emulator does not take.
    rng: ChaCha8Rng,
    stats: FrontendStats,
}

impl std::fmt::Debug for FrontendServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrontendServer")
            .field("params", &self.params)
            .field("stats", &self.stats)
            .finish_non_exhaustive()
    }
}

/// The request id of a datagram that may not decode (0 if unreadable).
fn request_id_of(d: &[u8]) -> u32 {
    match d.get(8..12) {
        Some(b) if d.starts_with(&protocol::MAGIC) => u32::from_le_bytes([b[0], b[1], b[2], b[3]]),
        _ => 0,
    }
}

/// wᴴ a_g(u, v) for a beam given by explicit l-bit phase codes
/// (w_n = exp(j 2π c_n / 2^l)/√N, element order n = ix·ny + iy).
pub fn codes_coupling(upa: &Upa, bits: u8, codes: &[u8], u: f64, v: f64) -> Complex64 {
    upa.response(u, v)
        .iter()
        .zip(codes_weights(upa, bits, codes))
        .map(|(a, w)| w.conj() * a)
        .sum()
}

/// The unit-norm weights w_n = exp(j 2π c_n / 2^l)/√N of explicit codes.
pub fn codes_weights(upa: &Upa, bits: u8, codes: &[u8]) -> Vec<Complex64> {
    let step = 2.0 * std::f64::consts::PI / f64::from(1u32 << bits);
    let s = 1.0 / (upa.len() as f64).sqrt();
    codes.iter().map(|&c| Complex64::from_polar(s, f64::from(c) * step)).collect()
}

/// wᴴ(channel) of explicit codes: against the impaired response h when
/// the world has RF impairments, else against a_g(u, v).
fn codes_against(rf: Option<&RfChannel>, upa: &Upa, bits: u8, codes: &[u8], u: f64, v: f64) -> Complex64 {
    match rf {
        Some(ch) => ch.coupling_weights(&codes_weights(upa, bits, codes)),
        None => codes_coupling(upa, bits, codes, u, v),
    }
}

/// Why a request is refused: the error reply's code and message.
enum Refusal {
    Code(ErrorCode, String),
}

impl FrontendServer {
    pub fn new(params: FrontendParams) -> anyhow::Result<Self> {
        anyhow::ensure!(params.snr_db.is_finite(), "--snr must be finite");
        anyhow::ensure!(
            params.nu >= 1 && !params.upa.is_empty(),
            "array sizes must be ≥ 1"
        );
        let site = Geodetic::new(params.site.lat_deg, params.site.lon_deg, params.site.alt_m)
            .map_err(|e| anyhow::anyhow!("site: {e}"))?;
        let mut emu = Emulator::new(
            site,
            params.mount,
            params.upa,
            params.nu,
            params.snr_db,
            params.seed,
        )
        .map_err(|e| anyhow::anyhow!(e))?;
        emu.max_extrapolation_s = params.max_extrapolation_s;
        emu.fov = params.fov;
        emu.set_impairments(&params.impairments, params.gs_array_height_m)
            .map_err(|e| anyhow::anyhow!(e))?;
        let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
        rng.set_stream(1);
        Ok(Self {
            emu,
            params,
            rng,
            stats: FrontendStats::default(),
        })
    }

    pub fn params(&self) -> &FrontendParams {
        &self.params
    }

    pub fn stats(&self) -> &FrontendStats {
        &self.stats
    }

    /// The library emulator (truth per vehicle, geometry).
    pub fn emulator(&self) -> &Emulator {
        &self.emu
    }

    /// A truth-channel datagram received at `t` (emulator clock, s).
    pub fn on_truth(&mut self, t: f64, data: &[u8]) {
        self.stats.truth_datagrams += 1;
        let mut items = Vec::new();
        let site = *self.emu.site();
        truth_channel::decode_datagram(&site, t, data, &mut items);
        for (sysid, item) in items {
            let kind = match &item {
                TruthItem::State(_) => 0,
                TruthItem::Precoder(_) => 1,
                TruthItem::Ignored => {
                    self.stats.truth_ignored += 1;
                    continue;
                }
                TruthItem::Bad => {
                    self.stats.truth_bad += 1;
                    continue;
                }
            };
            match (kind, truth_channel::apply(&mut self.emu, sysid, item)) {
                (0, Ok(_)) => self.stats.sim_states += 1,
                (0, Err(e)) => {
                    self.stats.sim_states_rejected += 1;
                    tracing::debug!(sysid, error = %e, "SIM_STATE refused");
                }
                _ => self.stats.ua_hats += 1,
            }
        }
    }

    /// A request datagram received at `t` (emulator clock, s; also the
    /// measurement time) and `unix_us` (the same instant, µs since the Unix
    /// epoch, for the reply's timestamps). Returns the reply datagram, if any.
    pub fn on_request(&mut self, t: f64, unix_us: u64, data: &[u8]) -> Option<Vec<u8>> {
        self.stats.requests += 1;
        let request_id = request_id_of(data);
        let result = match protocol::decode(data) {
            Err(e) => {
                let code = match e {
                    DecodeError::UnsupportedVersion(_) => ErrorCode::UnsupportedVersion,
                    _ => ErrorCode::Malformed,
                };
                Err(Refusal::Code(code, e.to_string()))
            }
            Ok(Packet { request_id, body }) => match body {
                Body::Measure(m) => self.measure(t, unix_us, m).map(|b| Packet {
                    request_id,
                    body: b,
                }),
                Body::Steer(s) => self.steer(t, unix_us, s).map(|b| Packet {
                    request_id,
                    body: b,
                }),
                Body::Error(_) | Body::MeasureReply(_) | Body::SteerAck(_) => {
                    // Not requests; answering them could start a ping-pong.
                    self.stats.not_requests += 1;
                    return None;
                }
            },
        };
        let packet = match result {
            Ok(p) => p,
            Err(Refusal::Code(code, message)) => self.error(request_id, code, message),
        };
        match protocol::encode(&packet) {
            Ok(b) => Some(b),
            Err(e) => {
                tracing::error!(error = %e, "cannot encode reply");
                let p = self.error(
                    request_id,
                    ErrorCode::Internal,
                    format!("cannot encode reply: {e}"),
                );
                protocol::encode(&p).ok()
            }
        }
    }

    fn error(&mut self, request_id: u32, code: ErrorCode, mut message: String) -> Packet {
        match code {
            ErrorCode::Malformed => self.stats.err_malformed += 1,
            ErrorCode::UnsupportedVersion => self.stats.err_unsupported_version += 1,
            ErrorCode::UnknownVehicle => self.stats.err_unknown_vehicle += 1,
            ErrorCode::Busy => self.stats.err_no_truth += 1,
            _ => self.stats.err_internal += 1,
        }
        if message.len() > protocol::MAX_ERROR_MESSAGE {
            let mut cut = protocol::MAX_ERROR_MESSAGE;
            while !message.is_char_boundary(cut) {
                cut -= 1;
            }
            message.truncate(cut);
        }
        tracing::debug!(?code, %message, "request refused");
        Packet {
            request_id,
            body: Body::Error(ErrorReply { code, message }),
        }
    }

    /// Is there usable truth for `sysid` at `t`?
    fn check_truth(&self, sysid: u8, t: f64) -> Result<(), Refusal> {
        if !self.emu.vehicles().any(|s| s == sysid) {
            return Err(Refusal::Code(
                ErrorCode::UnknownVehicle,
                format!("no truth received for vehicle {sysid}"),
            ));
        }
        if self.emu.geometry(sysid, t).is_none() {
            return Err(Refusal::Code(
                ErrorCode::Busy,
                format!(
                    "no current truth for vehicle {sysid} (newest sample older than {} s)",
                    self.params.max_extrapolation_s
                ),
            ));
        }
        Ok(())
    }

    fn check_codes(&self, phase: &Phase) -> Result<(), Refusal> {
        if let Phase::Codes { n_elements, .. } = phase {
            if usize::from(*n_elements) != self.params.upa.len() {
                return Err(Refusal::Code(
                    ErrorCode::Malformed,
                    format!(
                        "{n_elements} phase codes per beam; this array has {} elements",
                        self.params.upa.len()
                    ),
                ));
            }
        }
        Ok(())
    }

    fn array_beam(phase: &Phase, u: f64, v: f64) -> ArrayBeam {
        match phase {
            Phase::Quantised { bits } => ArrayBeam::quantised(u, v, *bits),
            Phase::PerAxis { bits } => ArrayBeam::per_axis(u, v, *bits),
            _ => ArrayBeam::exact(u, v),
        }
    }

    fn measure(&mut self, t: f64, unix_us: u64, m: MeasureRequest) -> Result<Body, Refusal> {
        let sysid = m.vehicle.sysid;
        self.check_truth(sysid, t)?;
        self.check_codes(&m.phase)?;
        let magnitudes = match &m.phase {
            Phase::Codes {
                bits,
                n_elements,
                codes,
            } => self.measure_codes(sysid, t, *bits, usize::from(*n_elements), codes)?,
            phase => {
                let beams: Vec<ArrayBeam> = m
                    .beams
                    .iter()
                    .map(|b| Self::array_beam(phase, b.u, b.v))
                    .collect();
                self.emu
                    .measure(sysid, t, &beams)
                    .map_err(|e| Refusal::Code(ErrorCode::Busy, e.to_string()))?
                    .magnitudes
            }
        };
        self.stats.measures += 1;
        self.stats.pilots += magnitudes.len() as u64;
        Ok(Body::MeasureReply(MeasureReply {
            vehicle: m.vehicle,
            t_meas_us: unix_us,
            duration_us: 0,
            magnitudes,
        }))
    }

    /// Pilots for beams given as explicit phase codes (SPEC §2 signal model:
    /// one block phase μ, fresh noise per pilot).
    fn measure_codes(
        &mut self,
        sysid: u8,
        t: f64,
        bits: u8,
        n: usize,
        codes: &[u8],
    ) -> Result<Vec<f64>, Refusal> {
        let (u, v, u_a, ua_hat) = self.geometry(sysid, t)?;
        let rf = self.rf_channel(sysid, t)?;
        let ch = LosChannel {
            upa: self.params.upa,
            nu: self.params.nu,
            u,
            v,
            u_a,
        };
        let uav = rf.as_ref().map_or_else(|| ch.uav_coupling(ua_hat), |c| c.uav_coupling);
        let mu = Complex64::from_polar(1.0, self.rng.random::<f64>() * 2.0 * std::f64::consts::PI);
        let sigma = (1.0 / db_to_linear(self.params.snr_db) / 2.0).sqrt();
        let upa = self.params.upa;
        Ok(codes
            .chunks(n)
            .map(|c| {
                let clean = mu * codes_against(rf.as_ref(), &upa, bits, c, u, v) * uav;
                let noise = Complex64::new(self.gauss(), self.gauss()) * sigma;
                (clean + noise).norm()
            })
            .collect())
    }

    /// A standard normal draw (Box–Muller).
    fn gauss(&mut self) -> f64 {
        let u1: f64 = 1.0 - self.rng.random::<f64>(); // (0, 1]
        let u2: f64 = self.rng.random();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// The impaired channel, when the world has RF impairments.
    fn rf_channel(&self, sysid: u8, t: f64) -> Result<Option<RfChannel>, Refusal> {
        self.emu
            .rf_channel(sysid, t)
            .map_err(|e| Refusal::Code(ErrorCode::Busy, e.to_string()))
    }

    fn geometry(&self, sysid: u8, t: f64) -> Result<(f64, f64, f64, f64), Refusal> {
        self.emu.geometry(sysid, t).map(|g| (g.u, g.v, g.u_a, g.u_a_hat)).ok_or_else(|| {
            Refusal::Code(
                ErrorCode::Busy,
                format!("no current truth for vehicle {sysid}"),
            )
        })
    }

    fn steer(&mut self, t: f64, unix_us: u64, s: SteerRequest) -> Result<Body, Refusal> {
        let sysid = s.vehicle.sysid;
        self.check_truth(sysid, t)?;
        self.check_codes(&s.phase)?;
        let (gain, se) = match &s.phase {
            Phase::Codes { bits, codes, .. } => {
                let (u, v, u_a, ua_hat) = self.geometry(sysid, t)?;
                let p = &self.params;
                if let Some(ch) = self.rf_channel(sysid, t)? {
                    ch.evaluate_coupling(codes_against(Some(&ch), &p.upa, *bits, codes, u, v), p.snr_db)
                } else {
                let g = codes_coupling(&p.upa, *bits, codes, u, v).norm_sqr() / p.upa.len() as f64;
                let ga = LosChannel {
                    upa: p.upa,
                    nu: p.nu,
                    u,
                    v,
                    u_a,
                }
                .uav_gain(ua_hat);
                (
                    g,
                    spectral_efficiency(p.snr_db, p.upa.nx, p.upa.ny, p.nu, g, ga),
                )
                }
            }
            phase => {
                let beam = Self::array_beam(phase, s.beam.u, s.beam.v);
                let ack = self
                    .emu
                    .steer(sysid, t, &beam)
                    .map_err(|e| Refusal::Code(ErrorCode::Busy, e.to_string()))?;
                (
                    ack.gain_achieved.unwrap_or(0.0),
                    ack.se_achieved.unwrap_or(0.0),
                )
            }
        };
        self.stats.steers += 1;
        // Clamp round-off (a perfect beam gives 1 + 1e-16) into the protocol's range.
        let finite = |x: f64| if x.is_finite() { x.max(0.0) } else { 0.0 };
        Ok(Body::SteerAck(SteerAck {
            vehicle: s.vehicle,
            t_us: unix_us,
            gain: Some(finite(gain)),
            se: Some(finite(se)),
        }))
    }
}

// ---------------------------------------------------------------- shell --

/// Options of [`run_frontend`] / [`spawn_frontend`] (the `frontend` subcommand).
#[derive(Debug, Clone)]
pub struct FrontendOptions {
    /// Request socket (`--listen udpin:HOST:PORT`).
    pub listen: HostPort,
    /// Truth-channel socket (`--truth udpin:HOST:PORT`).
    pub truth: HostPort,
    pub params: FrontendParams,
    /// Log the counters this often (`None`: only at the end).
    pub stats_period: Option<Duration>,
}

impl FrontendOptions {
    pub fn new(listen: HostPort, truth: HostPort, params: FrontendParams) -> Self {
        Self {
            listen,
            truth,
            params,
            stats_period: None,
        }
    }
}

/// A running front-end emulator.
#[derive(Debug)]
pub struct FrontendHandle {
    /// The bound request address (useful with port 0).
    pub listen_addr: SocketAddr,
    /// The bound truth address.
    pub truth_addr: SocketAddr,
    live: Arc<Mutex<FrontendStats>>,
    stop: watch::Sender<bool>,
    join: JoinHandle<anyhow::Result<FrontendStats>>,
}

impl FrontendHandle {
    /// Live counters.
    pub fn stats(&self) -> FrontendStats {
        match self.live.lock() {
            Ok(s) => *s,
            Err(p) => *p.into_inner(),
        }
    }

    /// Stop and return the final counters.
    pub async fn stop(self) -> anyhow::Result<FrontendStats> {
        let _ = self.stop.send(true);
        self.join.await.context("front-end task panicked")?
    }
}

async fn bind(hp: &HostPort, what: &str) -> anyhow::Result<UdpSocket> {
    let addr = tokio::net::lookup_host(hp.to_string())
        .await
        .with_context(|| format!("cannot resolve {what} {hp}"))?
        .next()
        .with_context(|| format!("{what} {hp}: no address"))?;
    UdpSocket::bind(addr)
        .await
        .with_context(|| format!("cannot bind {what} {addr}"))
}

/// Bind both sockets and start serving.
pub async fn spawn_frontend(opts: FrontendOptions) -> anyhow::Result<FrontendHandle> {
    let server = FrontendServer::new(opts.params.clone())?;
    let req = bind(&opts.listen, "--listen").await?;
    let truth = bind(&opts.truth, "--truth").await?;
    let listen_addr = req.local_addr()?;
    let truth_addr = truth.local_addr()?;
    tracing::info!(%listen_addr, %truth_addr, snr_db = opts.params.snr_db, "front-end emulator serving");
    let live = Arc::new(Mutex::new(FrontendStats::default()));
    let (stop, stop_rx) = watch::channel(false);
    let join = tokio::spawn(serve(
        server,
        req,
        truth,
        live.clone(),
        stop_rx,
        opts.stats_period,
    ));
    Ok(FrontendHandle {
        listen_addr,
        truth_addr,
        live,
        stop,
        join,
    })
}

/// Serve until `shutdown` resolves; returns the final counters.
pub async fn run_frontend(
    opts: FrontendOptions,
    shutdown: impl Future<Output = ()>,
) -> anyhow::Result<FrontendStats> {
    let h = spawn_frontend(opts).await?;
    shutdown.await;
    h.stop().await
}

async fn serve(
    mut server: FrontendServer,
    req: UdpSocket,
    truth: UdpSocket,
    live: Arc<Mutex<FrontendStats>>,
    mut stop: watch::Receiver<bool>,
    stats_period: Option<Duration>,
) -> anyhow::Result<FrontendStats> {
    let start = Instant::now();
    let mut rbuf = vec![0u8; 65_536];
    let mut tbuf = vec![0u8; 65_536];
    let mut recv_errors = 0u64;
    let mut send_errors = 0u64;
    let period = stats_period.unwrap_or(Duration::from_secs(3600));
    let mut next_log = start + period;
    loop {
        tokio::select! {
            r = stop.changed() => {
                if r.is_err() || *stop.borrow() {
                    break;
                }
            }
            r = req.recv_from(&mut rbuf) => match r {
                Ok((n, src)) => {
                    let t = start.elapsed().as_secs_f64();
                    if let Some(reply) = server.on_request(t, unix_time_us(), &rbuf[..n]) {
                        if let Err(e) = req.send_to(&reply, src).await {
                            send_errors += 1;
                            tracing::debug!(%src, error = %e, "reply not sent");
                        }
                    }
                }
                Err(e) => {
                    recv_errors += 1;
                    tracing::debug!(error = %e, "request recv failed");
                    tokio::time::sleep(Duration::from_millis(1)).await;
                }
            },
            r = truth.recv_from(&mut tbuf) => match r {
                Ok((n, _)) => server.on_truth(start.elapsed().as_secs_f64(), &tbuf[..n]),
                Err(e) => {
                    recv_errors += 1;
                    tracing::debug!(error = %e, "truth recv failed");
                    tokio::time::sleep(Duration::from_millis(1)).await;
                }
            },
            () = tokio::time::sleep_until(next_log) => {
                next_log += period;
                tracing::info!(stats = %server.stats(), "front-end emulator");
            }
        }
        if let Ok(mut g) = live.lock() {
            *g = *server.stats();
        }
    }
    let s = *server.stats();
    if let Ok(mut g) = live.lock() {
        *g = s;
    }
    tracing::info!(stats = %s, recv_errors, send_errors, "front-end emulator stopped");
    Ok(s)
}
