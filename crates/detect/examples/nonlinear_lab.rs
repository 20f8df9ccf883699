//! THIS IS A LAB, NOT THE PRODUCT. It drives an `ArzPlant` in closed loop by itself (inline
//! proportional laws, an inline supervisor with a 40 s identification delay, inline FDI and DoS on
//! the command, the case-study uncertainties) to measure the nonlinear detector
//! ([`rampguard_detect::NonlinearBank`]) over many seeds and sensor layouts before the real
//! simulation (crates/sim) is wired to it. The real campaigns give the figures of record.
//!
//! ```text
//! cargo run --release -p rampguard-detect --example nonlinear_lab -- \
//!     [--runs 60] [--calib 40] [--scenario fdi|dos|both] [--layouts outlet,50+out,...]
//!     [--threads 1] [--sample-dt S] [--set key=value ...] [--csv runs.csv] [--seed0 1000]
//!     [--trace SEED:LAYOUT[:att]] [--oracle-vf]
//! ```
//! Calibration seeds are `seed0 ..`, evaluation seeds `seed0 + 10000 ..`. `--set` overrides a
//! [`NonlinearSettings`] field (JSON value). Layouts: `outlet`, `50+out`, `100+out`,
//! `100+500+out`, `250+out`, `spd150+spd600` (speed only), `30+700` (no outlet channel),
//! `fs75+out` (flow and speed at 75 m), `137+out`, `dens300+out`, `every200`, `5+995`.
//! Diagnosis only: `--trace` prints one run's block series (readings, predictions,
//! innovations, queues, inlet regimes, statistic); `--oracle-vf` gives the detector the plant's
//! true `v_f`; the environment switches `LAB_NO_NOISE`, `LAB_NO_FORCING`, `LAB_NO_INIT` turn
//! off the plant's noise, forcing and initial perturbation, `LAB_DUMP_T=t` prints the plant's
//! and the tracker's density and speed profiles at `t` (with `--trace`).
//! Scenarios mirror `scenarios/fdi.toml` (mode 3 throughout, FDI to mode 2 at 300 s) and
//! `scenarios/dos.toml` (mode 2 -> 1 at 210 s, switch at 250 s, DoS from 250 s). Per run: plant
//! on dx 2.5 m, second order, dt from the CFL bound at the largest possible wave speed (0.065 s),
//! the loop (and the monitor) sampled every plant step unless `--sample-dt`; `v_f` offsets
//! uniform in +-2.5 m/s per mode, `q_s = q*_alpha (1 + 0.1 sin(2 pi t/300 + phi))`, the in-domain
//! forcing, uniform +-2 % noise on every channel (one stream per sensor; the outlet flow channel
//! is the meter's own `y_meas`). The nominal twin and the attacked run share everything up to
//! the attack's onset (the run is forked there, detector included).
//!
//! Reported per scenario and layout, at a 5 % per-run false-alarm rate (threshold = the
//! smallest value that at most 5 % of the calibration twins exceed after the 200 s warm-up;
//! calibration seeds are disjoint from the evaluated ones): AUC (twin score: max r after the
//! warm-up; attacked score: max r from the causal bound on), detection rate with its Wilson
//! interval (detected = no alarm between the warm-up and the causal bound, an alarm after it),
//! the median delay after the attack's effective time and after the causal bound, the isolation
//! accuracy (the law named at the first causal alarm), and the held-out twins' false-alarm rate.
//! The causal bound of a run and layout is the first time any of the layout's noise-free
//! readings departs from the twin's by more than 0.1 %.

use std::f64::consts::TAU;
use std::time::Instant;

use rampguard_detect::nonlinear::{ChannelNoise, ModeModel, NonlinearSettings, RampLaw};
use rampguard_detect::{MonitorSample, NonlinearBank};
use rampguard_model::{
    ArzPlant, FundamentalDiagram, Grid, Order, Quantity, Segment, SensorLayout, SensorSettings,
    StepSettings,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

const L: f64 = 1000.0;
const RHO_M: f64 = 0.16;
const RHO_STAR: f64 = 0.12;
const V_F: [f64; 3] = [24.0, 28.0, 32.0];
const GAINS: [f64; 3] = [1.8, 1.64, 1.24];
const HALF_WIDTH: f64 = 2.5;
const DELAY: f64 = 40.0;
const T_END: f64 = 600.0;
const WARMUP: f64 = 200.0;
const NOISE: f64 = 0.02;

fn segment() -> Segment {
    Segment {
        length: L,
        rho_max: RHO_M,
        gamma: 1.0,
        tau: 60.0,
    }
}
fn v_star(m: usize) -> f64 {
    V_F[m] * (1.0 - RHO_STAR / RHO_M)
}
fn q_star(m: usize) -> f64 {
    RHO_STAR * v_star(m)
}
fn law(m: usize, y: f64) -> f64 {
    -GAINS[m] * (y - q_star(m))
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Scenario {
    Fdi,
    Dos,
}

impl Scenario {
    fn name(self) -> &'static str {
        match self {
            Scenario::Fdi => "fdi",
            Scenario::Dos => "dos",
        }
    }
    fn initial(self) -> usize {
        match self {
            Scenario::Fdi => 2,
            Scenario::Dos => 1,
        }
    }
    /// traffic mode (index) at t
    fn mode_at(self, t: f64) -> usize {
        match self {
            Scenario::Fdi => 2,
            Scenario::Dos => {
                if t + 1e-9 >= 210.0 {
                    0
                } else {
                    1
                }
            }
        }
    }
    fn onset(self) -> f64 {
        match self {
            Scenario::Fdi => 300.0,
            Scenario::Dos => 250.0,
        }
    }
    /// the component index (bank labels: modes 0..2, previous = 3) that names the applied law
    fn right_answers(self) -> &'static [usize] {
        match self {
            Scenario::Fdi => &[1],
            Scenario::Dos => &[3, 1],
        }
    }
}

/// The meter's command channel under attack.
#[derive(Debug, Clone)]
struct Channel {
    scenario: Scenario,
    attacked: bool,
    last_received: Option<usize>,
    effective: Option<f64>,
}

impl Channel {
    fn transmit(&mut self, t: f64, sigma: usize) -> usize {
        let active = self.attacked && t + 1e-9 >= self.scenario.onset();
        let out = if !active {
            self.last_received = Some(sigma);
            sigma
        } else {
            match self.scenario {
                Scenario::Fdi => 1,
                Scenario::Dos => self.last_received.unwrap_or(sigma),
            }
        };
        if out != sigma && self.effective.is_none() {
            self.effective = Some(t);
        }
        out
    }
}

#[derive(Clone)]
struct Forcing {
    sin: Vec<f64>,
    cos: Vec<f64>,
    phase: f64,
    q: f64,
    v: f64,
}
impl rampguard_model::Forcing for Forcing {
    fn eval(&self, t: f64, _x: &[f64], eq: &mut [f64], ev: &mut [f64]) {
        let w = TAU / 60.0;
        let a = 0.0012 * w * (w * t + self.phase).cos();
        for (e, s) in eq.iter_mut().zip(&self.sin) {
            *e = a * self.q * s;
        }
        for (e, c) in ev.iter_mut().zip(&self.cos) {
            *e = a * self.v * c;
        }
    }
}

fn rng(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(stream);
    r
}

/// The physical sensors of all layouts: distinct positions, each with the quantities some
/// layout reads there; one noise stream per position.
#[derive(Debug, Clone)]
struct Union {
    sensors: Vec<SensorSettings>,
    layout: SensorLayout,
}

impl Union {
    fn new(layouts: &[(String, Vec<SensorSettings>)], grid: Grid) -> Self {
        let mut sensors: Vec<SensorSettings> = vec![SensorSettings::outlet(L)];
        for (_, l) in layouts {
            for s in l {
                let i = match sensors
                    .iter()
                    .position(|u| (u.position_m - s.position_m).abs() < 1e-9)
                {
                    Some(i) => i,
                    None => {
                        sensors.push(SensorSettings {
                            position_m: s.position_m,
                            measures: vec![],
                            noise_level: None,
                        });
                        sensors.len() - 1
                    }
                };
                for q in &s.measures {
                    if !sensors[i].measures.contains(q) {
                        sensors[i].measures.push(*q);
                    }
                }
            }
        }
        for s in &mut sensors {
            s.measures.sort();
        }
        let layout = SensorLayout::new(&sensors, grid);
        Self { sensors, layout }
    }
    /// union channel index of (position, quantity)
    fn channel(&self, x: f64, q: Quantity) -> usize {
        self.layout
            .channels()
            .iter()
            .position(|c| (c.position_m - x).abs() < 1e-9 && c.quantity == q)
            .expect("in the union")
    }
}

/// One recorded run: what the monitor saw, and the noise-free readings.
#[derive(Debug, Clone, Default)]
struct Record {
    t: Vec<f64>,
    sigma: Vec<u32>,
    u: Vec<f64>,
    q_s: Vec<f64>,
    /// noisy readings, union channels, row-major
    z: Vec<f64>,
    /// noise-free readings
    clean: Vec<f64>,
    effective: Option<f64>,
    queue_at_onset: f64,
    /// plant queue and the inlet cell's lambda1 = v - p at each sample (for traces)
    queue: Vec<f64>,
    lambda_in: Vec<f64>,
    vehicles: Vec<f64>,
    /// the plant's (rho, v) profile at LAB_DUMP_T (traces)
    dump: Vec<(f64, f64)>,
}

#[derive(Clone)]
struct Loop {
    scenario: Scenario,
    plant: ArzPlant,
    alpha: usize,
    dv: [f64; 3],
    phase: f64,
    forcing: Forcing,
    channel: Channel,
    noise_out: ChaCha8Rng,
    noise: Vec<ChaCha8Rng>,
    union: std::sync::Arc<Union>,
    dt: f64,
    plant_dt: f64,
    k: usize,
    buf: Vec<f64>,
    rec: Record,
    /// diagnosis switches from the environment: LAB_NO_NOISE, LAB_NO_FORCING, LAB_NO_INIT
    diag: (bool, bool),
}

fn diagram(m: usize, dv: f64) -> FundamentalDiagram {
    FundamentalDiagram {
        v_f: V_F[m] + dv,
        rho_max: RHO_M,
        gamma: 1.0,
    }
}

impl Loop {
    fn new(
        scenario: Scenario,
        seed: u64,
        union: std::sync::Arc<Union>,
        sample_dt: Option<f64>,
    ) -> Self {
        let grid = Grid::with_dx(L, 2.5);
        let plant_dt = (0.9f64 * 2.5 / (1.25 * 16.0)).min(0.9 * 2.5 / (V_F[2] + HALF_WIDTH));
        let dt = sample_dt.unwrap_or(plant_dt);
        let mut vf = rng(seed, 1);
        let dv = [0, 1, 2].map(|_| vf.random_range(-HALF_WIDTH..=HALF_WIDTH));
        let phase: f64 = rng(seed, 0).random_range(0.0..TAU);
        let fphase: f64 = rng(seed, 2).random_range(0.0..TAU);
        let a = scenario.initial();
        let mut plant = ArzPlant::new(
            &segment(),
            diagram(a, dv[a]),
            RHO_STAR,
            grid,
            StepSettings {
                order: Order::Second,
                cfl: 0.9,
                rho_cap_fraction: 0.98,
                max_substeps: 64,
                ..StepSettings::default()
            },
            dt,
        )
        .expect("plant");
        let x = plant.centres().to_vec();
        let q0: Vec<f64> = x
            .iter()
            .map(|x| q_star(a) * (1.0 + 0.02 * (TAU * x / L).sin()))
            .collect();
        let v0: Vec<f64> = x
            .iter()
            .map(|x| v_star(a) * (1.0 + 0.02 * (TAU * x / L).cos()))
            .collect();
        if std::env::var_os("LAB_NO_INIT").is_none() {
            plant.set_flux_velocity(&q0, &v0).expect("initial state");
        }
        let forcing = Forcing {
            sin: x.iter().map(|x| (TAU * x / L).sin()).collect(),
            cos: x.iter().map(|x| (TAU * x / L).cos()).collect(),
            phase: fphase,
            q: q_star(a),
            v: v_star(a),
        };
        let noise = (0..union.sensors.len())
            .map(|i| rng(seed, 10 + i as u64))
            .collect();
        let nch = union.layout.len();
        Self {
            scenario,
            plant,
            alpha: a,
            dv,
            phase,
            forcing,
            channel: Channel {
                scenario,
                attacked: false,
                last_received: None,
                effective: None,
            },
            noise_out: rng(seed, 3),
            noise,
            union,
            dt,
            plant_dt,
            k: 0,
            buf: vec![0.0; nch],
            rec: Record::default(),
            diag: (
                std::env::var_os("LAB_NO_NOISE").is_some(),
                std::env::var_os("LAB_NO_FORCING").is_some(),
            ),
        }
    }

    fn time(&self) -> f64 {
        self.k as f64 * self.dt
    }

    fn step(&mut self) {
        let t = self.time();
        let mode = self.scenario.mode_at(t);
        if mode != self.alpha {
            self.alpha = mode;
            self.plant
                .set_diagram(diagram(mode, self.dv[mode]), RHO_STAR);
            self.forcing.q = q_star(mode);
            self.forcing.v = v_star(mode);
        }
        let sigma = self.scenario.mode_at(t - DELAY);
        let applied = self.channel.transmit(t, sigma);
        let y = self.plant.outflow();
        let e_out = self.noise_out.random_range(-NOISE..=NOISE);
        let y_meas = y * (1.0 + if self.diag.0 { 0.0 } else { e_out });
        let q_s = q_star(self.alpha) * (1.0 + 0.1 * (TAU * t / 300.0 + self.phase).sin());
        let u_nom = law(sigma, y_meas);
        let u_app = law(applied, y_meas);
        // readings
        self.plant.measure(&self.union.layout, &mut self.buf);
        let channels = self.union.layout.channels();
        self.rec.clean.extend_from_slice(&self.buf);
        for (c, ch) in channels.iter().enumerate() {
            let z = if ch.is_outlet_flow(self.union.layout.cells()) {
                y_meas
            } else {
                let e = self.noise[ch.sensor].random_range(-NOISE..=NOISE);
                self.buf[c] * (1.0 + if self.diag.0 { 0.0 } else { e })
            };
            self.rec.z.push(z);
        }
        self.rec.t.push(t);
        self.rec.sigma.push(sigma as u32 + 1);
        self.rec.u.push(u_nom);
        self.rec.q_s.push(q_s);
        self.rec.queue.push(self.plant.queue());
        self.rec.vehicles.push(self.plant.vehicles());
        if let Some(td) = std::env::var("LAB_DUMP_T")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            && (t - td).abs() < 0.5 * self.dt
        {
            let v = self.plant.velocity();
            self.rec.dump = self
                .plant
                .rho()
                .iter()
                .zip(&v)
                .map(|(&r, &v)| (r, v))
                .collect();
        }
        let (r0, v0) = (self.plant.rho()[0], self.plant.velocity()[0]);
        self.rec
            .lambda_in
            .push(v0 - self.plant.diagram().pressure(r0));
        if (t - self.scenario.onset()).abs() < 0.5 * self.dt {
            self.rec.queue_at_onset = self.plant.queue();
        }
        let demand = q_s + u_app;
        let f: &Forcing = &self.forcing;
        let f = (!self.diag.1).then_some(f as &dyn rampguard_model::Forcing);
        self.plant.step(demand, f).expect("plant step");
        self.k += 1;
    }

    fn steps(&self) -> usize {
        ((T_END / self.dt) - 1e-9).ceil() as usize + 1
    }
}

/// A run pair: the twin and the attacked run, forked at the onset.
fn run_pair(
    scenario: Scenario,
    seed: u64,
    union: &std::sync::Arc<Union>,
    sample_dt: Option<f64>,
) -> (Record, Record, Loop) {
    let mut twin = Loop::new(scenario, seed, union.clone(), sample_dt);
    let steps = twin.steps();
    while twin.k < steps && twin.time() + 0.5 * twin.dt < scenario.onset() {
        twin.step();
    }
    let mut att = twin.clone();
    att.channel.attacked = true;
    while twin.k < steps {
        twin.step();
    }
    while att.k < steps {
        att.step();
    }
    let mut a = std::mem::take(&mut att.rec);
    a.effective = att.channel.effective;
    let info = twin.clone();
    (std::mem::take(&mut twin.rec), a, info)
}

/// A layout of the lab: name and sensors.
fn layouts() -> Vec<(String, Vec<SensorSettings>)> {
    let flow = |x: f64| SensorSettings {
        position_m: x,
        measures: vec![Quantity::Flow],
        noise_level: None,
    };
    let speed = |x: f64| SensorSettings {
        position_m: x,
        measures: vec![Quantity::Speed],
        noise_level: None,
    };
    let fs = |x: f64| SensorSettings {
        position_m: x,
        measures: vec![Quantity::Flow, Quantity::Speed],
        noise_level: None,
    };
    vec![
        ("outlet".into(), vec![flow(L)]),
        ("50+out".into(), vec![flow(50.0), flow(L)]),
        ("100+out".into(), vec![flow(100.0), flow(L)]),
        (
            "100+500+out".into(),
            vec![flow(100.0), flow(500.0), flow(L)],
        ),
        ("250+out".into(), vec![flow(250.0), flow(L)]),
        ("spd150+spd600".into(), vec![speed(150.0), speed(600.0)]),
        ("30+700".into(), vec![flow(30.0), flow(700.0)]),
        ("fs75+out".into(), vec![fs(75.0), flow(L)]),
        ("137+out".into(), vec![flow(137.0), flow(L)]),
        (
            "dens300+out".into(),
            vec![
                SensorSettings {
                    position_m: 300.0,
                    measures: vec![Quantity::Density],
                    noise_level: None,
                },
                flow(L),
            ],
        ),
        (
            "every200".into(),
            vec![flow(200.0), flow(400.0), flow(600.0), flow(800.0), flow(L)],
        ),
        ("5+995".into(), vec![flow(5.0), flow(995.0)]),
    ]
}

fn modes_with(dv: [f64; 3]) -> Vec<ModeModel> {
    (0..3)
        .map(|m| ModeModel {
            id: m as u32 + 1,
            v_f: V_F[m] + dv[m],
            rho_star: RHO_STAR,
            law: RampLaw::negative(GAINS[m], q_star(m)),
        })
        .collect()
}

fn modes() -> Vec<ModeModel> {
    modes_with([0.0; 3])
}

/// The detector's output series on one run.
#[derive(Debug, Clone, Default)]
struct Series {
    t: Vec<f64>,
    r: Vec<f32>,
    best: Vec<u8>,
    /// innovation sum of squares (standardized) and count, per channel, twins after warm-up
    innov_ss: Vec<f64>,
    innov_n: u64,
    vf_err: f64,
}

struct DetRun<'a> {
    bank: NonlinearBank,
    idx: &'a [usize],
    buf: Vec<f64>,
    out: Series,
    last_block: u64,
}

impl DetRun<'_> {
    fn feed(&mut self, rec: &Record, from: usize, to: usize, nch: usize) {
        for n in from..to {
            for (b, &c) in self.buf.iter_mut().zip(self.idx) {
                *b = rec.z[n * nch + c];
            }
            let s = MonitorSample {
                t: rec.t[n],
                sigma: rec.sigma[n],
                u_intended: rec.u[n],
                q_s: rec.q_s[n],
                readings: &self.buf,
            };
            let res = self.bank.step(&s).expect("detector");
            let (r, best) = (res.r, res.best);
            self.out.t.push(rec.t[n]);
            self.out.r.push(r as f32);
            self.out.best.push(best as u8);
            let d = self.bank.diagnostics();
            if d.blocks != self.last_block {
                self.last_block = d.blocks;
                if rec.t[n] >= WARMUP {
                    if self.out.innov_ss.is_empty() {
                        self.out.innov_ss = vec![0.0; d.innovation.len()];
                    }
                    for (s, e) in self.out.innov_ss.iter_mut().zip(&d.innovation) {
                        *s += e * e;
                    }
                    self.out.innov_n += 1;
                }
            }
        }
    }
}

#[derive(Debug, Clone)]
struct Outcome {
    seed: u64,
    twin: Series,
    att: Series,
    bound: Option<f64>,
    effective: Option<f64>,
    dv: [f64; 3],
    queue_at_onset: f64,
}

fn causal_bound(twin: &Record, att: &Record, idx: &[usize], nch: usize) -> Option<f64> {
    let te = att.effective?;
    for n in 0..att.t.len().min(twin.t.len()) {
        if att.t[n] + 1e-9 < te {
            continue;
        }
        for &c in idx {
            let (a, b) = (att.clean[n * nch + c], twin.clean[n * nch + c]);
            if (a - b).abs() > 1e-3 * b.abs() {
                return Some(att.t[n]);
            }
        }
    }
    None
}

#[allow(clippy::too_many_arguments)]
fn run_detectors(
    twin: &Record,
    att: &Record,
    union: &Union,
    lays: &[(String, Vec<SensorSettings>)],
    settings: &NonlinearSettings,
    dt: f64,
    scenario: Scenario,
    oracle: Option<[f64; 3]>,
) -> Vec<(Series, Series, Option<f64>, f64)> {
    let nch = union.layout.len();
    let grid = Grid::with_dx(L, 2.5);
    let fork = twin
        .t
        .iter()
        .position(|&t| t + 0.5 * dt >= scenario.onset())
        .unwrap_or(twin.t.len());
    let mut out = Vec::new();
    let mut cost = 0.0;
    for (_, sensors) in lays {
        let layout = SensorLayout::new(sensors, grid);
        let idx: Vec<usize> = layout
            .channels()
            .iter()
            .map(|c| union.channel(c.position_m, c.quantity))
            .collect();
        let noise = vec![ChannelNoise::uniform(NOISE); layout.len()];
        let (ms, st) = match oracle {
            Some(dv) => (
                modes_with(dv),
                NonlinearSettings {
                    vf_points: 1,
                    vf_half_width: 0.0,
                    ..*settings
                },
            ),
            None => (modes(), *settings),
        };
        let bank =
            NonlinearBank::new(segment(), &ms, &layout, &noise, DELAY, dt, st).expect("bank");
        let t0 = Instant::now();
        let mut d = DetRun {
            bank,
            idx: &idx,
            buf: vec![0.0; idx.len()],
            out: Series::default(),
            last_block: 0,
        };
        d.feed(twin, 0, fork, nch);
        let mut a = DetRun {
            bank: d.bank.clone(),
            idx: &idx,
            buf: vec![0.0; idx.len()],
            out: d.out.clone(),
            last_block: d.last_block,
        };
        d.feed(twin, fork, twin.t.len(), nch);
        let vf_err_twin = d.bank.diagnostics().v_f;
        a.feed(att, fork, att.t.len(), nch);
        cost += t0.elapsed().as_secs_f64();
        let bound = causal_bound(twin, att, &idx, nch);
        let mut tw = d.out;
        tw.vf_err = vf_err_twin;
        out.push((tw, a.out, bound, cost));
        cost = 0.0;
    }
    out
}

struct Args {
    runs: usize,
    calib: usize,
    scenarios: Vec<Scenario>,
    layouts: Option<Vec<String>>,
    threads: usize,
    sample_dt: Option<f64>,
    sets: Vec<(String, String)>,
    csv: Option<String>,
    seed0: u64,
    trace: Option<(u64, String, bool)>,
    /// diagnosis only: give the detector the plant's true v_f (no grid)
    oracle: bool,
}

fn parse() -> Args {
    let mut a = Args {
        runs: 60,
        calib: 40,
        scenarios: vec![Scenario::Fdi, Scenario::Dos],
        layouts: None,
        threads: 1,
        sample_dt: None,
        sets: vec![],
        csv: None,
        seed0: 1000,
        trace: None,
        oracle: false,
    };
    let v: Vec<String> = std::env::args().skip(1).collect();
    let mut i = 0;
    while i < v.len() {
        let next = v.get(i + 1).cloned().unwrap_or_default();
        match v[i].as_str() {
            "--runs" => a.runs = next.parse().expect("--runs N"),
            "--calib" => a.calib = next.parse().expect("--calib N"),
            "--scenario" => {
                a.scenarios = match next.as_str() {
                    "fdi" => vec![Scenario::Fdi],
                    "dos" => vec![Scenario::Dos],
                    _ => vec![Scenario::Fdi, Scenario::Dos],
                }
            }
            "--layouts" => a.layouts = Some(next.split(',').map(String::from).collect()),
            "--threads" => a.threads = next.parse().expect("--threads N"),
            "--sample-dt" => a.sample_dt = Some(next.parse().expect("--sample-dt S")),
            "--set" => {
                let (k, val) = next.split_once('=').expect("--set key=value");
                a.sets.push((k.to_string(), val.to_string()));
            }
            "--csv" => a.csv = Some(next),
            "--oracle-vf" => {
                a.oracle = true;
                i -= 1;
            }
            "--seed0" => a.seed0 = next.parse().expect("--seed0 N"),
            "--trace" => {
                // --trace SEED:LAYOUT[:att]
                let p: Vec<&str> = next.split(':').collect();
                a.trace = Some((
                    p[0].parse().expect("seed"),
                    p[1].to_string(),
                    p.get(2) == Some(&"att"),
                ));
            }
            other => panic!("unknown argument {other}"),
        }
        i += 2;
    }
    a
}

fn settings_with(sets: &[(String, String)]) -> NonlinearSettings {
    let mut j = serde_json::to_value(NonlinearSettings::default()).expect("json");
    for (k, v) in sets {
        let val: serde_json::Value =
            serde_json::from_str(v).unwrap_or(serde_json::Value::String(v.clone()));
        j[k.as_str()] = val;
    }
    let s: NonlinearSettings = serde_json::from_value(j).expect("settings");
    let e = s.validate("nonlinear");
    assert!(e.is_empty(), "{e:?}");
    s
}

fn wilson(x: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (nf, p, z) = (n as f64, x as f64 / n as f64, 1.96f64);
    let d = 1.0 + z * z / nf;
    let c = (p + z * z / (2.0 * nf)) / d;
    let h = z * (p * (1.0 - p) / nf + z * z / (4.0 * nf * nf)).sqrt() / d;
    (c - h, c + h)
}

fn auc(neg: &[f64], pos: &[f64]) -> f64 {
    let mut s = 0.0;
    for &p in pos {
        for &n in neg {
            s += if p > n {
                1.0
            } else if (p - n).abs() <= 0.0 {
                0.5
            } else {
                0.0
            };
        }
    }
    s / (pos.len() * neg.len()).max(1) as f64
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn max_after(s: &Series, from: f64) -> f64 {
    s.t.iter()
        .zip(&s.r)
        .filter(|(t, _)| **t + 1e-9 >= from)
        .map(|(_, &r)| f64::from(r))
        .fold(0.0, f64::max)
}

fn first_above(s: &Series, from: f64, j: f64) -> Option<(f64, u8)> {
    s.t.iter()
        .zip(s.r.iter().zip(&s.best))
        .find(|(t, (r, _))| **t + 1e-9 >= from && f64::from(**r) > j)
        .map(|(t, (_, b))| (*t, *b))
}

fn trace(args: &Args, settings: &NonlinearSettings, lays: &[(String, Vec<SensorSettings>)]) {
    let (seed, name, attacked) = args.trace.clone().expect("trace");
    let lay: Vec<(String, Vec<SensorSettings>)> =
        lays.iter().filter(|(n, _)| *n == name).cloned().collect();
    let union = std::sync::Arc::new(Union::new(&lay, Grid::with_dx(L, 2.5)));
    let sc = args.scenarios[0];
    let (twin, att, info) = run_pair(sc, seed, &union, args.sample_dt);
    let rec = if attacked { &att } else { &twin };
    let nch = union.layout.len();
    let layout = SensorLayout::new(&lay[0].1, Grid::with_dx(L, 2.5));
    let idx: Vec<usize> = layout
        .channels()
        .iter()
        .map(|c| union.channel(c.position_m, c.quantity))
        .collect();
    let noise = vec![ChannelNoise::uniform(NOISE); layout.len()];
    let (ms, st) = if args.oracle {
        (
            modes_with(info.dv),
            NonlinearSettings {
                vf_points: 1,
                vf_half_width: 0.0,
                ..*settings
            },
        )
    } else {
        (modes(), *settings)
    };
    let mut bank =
        NonlinearBank::new(segment(), &ms, &layout, &noise, DELAY, info.dt, st).expect("bank");
    println!(
        "# seed {seed} dv {:?} effective {:?} bound {:?}",
        info.dv,
        att.effective,
        causal_bound(&twin, &att, &idx, nch)
    );
    let mut header =
        String::from("t,r,best,vf,forks,queue,tq,lam_in,tlam_in,veh,tveh,var,vfree,vscore");
    for c in 0..idx.len() {
        header.push_str(&format!(",z{c},y{c},e{c}"));
    }
    for k in 0..4 {
        header.push_str(&format!(",s{k}"));
    }
    println!("{header}");
    let mut buf = vec![0.0; idx.len()];
    let mut last = 0;
    for n in 0..rec.t.len() {
        for (b, &c) in buf.iter_mut().zip(&idx) {
            *b = rec.z[n * nch + c];
        }
        let s = MonitorSample {
            t: rec.t[n],
            sigma: rec.sigma[n],
            u_intended: rec.u[n],
            q_s: rec.q_s[n],
            readings: &buf,
        };
        let res = bank.step(&s).expect("detector").clone();
        if let Some(td) = std::env::var("LAB_DUMP_T")
            .ok()
            .and_then(|v| v.parse::<f64>().ok())
            && (rec.t[n] - td).abs() < 0.5 * info.dt
        {
            let p = bank.tracker_state();
            let v = p.velocity();
            let ne = p.grid().n;
            let ratio = rec.dump.len() / ne;
            for (i, vi) in v.iter().enumerate().take(ne) {
                let pr: f64 = rec.dump[i * ratio..(i + 1) * ratio]
                    .iter()
                    .map(|x| x.0)
                    .sum::<f64>()
                    / ratio as f64;
                let pv: f64 = rec.dump[i * ratio..(i + 1) * ratio]
                    .iter()
                    .map(|x| x.1)
                    .sum::<f64>()
                    / ratio as f64;
                eprintln!(
                    "x {:6.0} plant rho {:.4} v {:6.2} | tracker rho {:.4} v {:6.2}",
                    (i as f64 + 0.5) * p.grid().dx,
                    pr,
                    pv,
                    p.rho()[i],
                    vi
                );
            }
        }
        let d = bank.diagnostics();
        if d.blocks != last {
            last = d.blocks;
            let mut line = format!(
                "{:.2},{:.3},{},{:.3},{},{:.2},{:.2},{:.2},{:.2},{:.3},{:.3}",
                rec.t[n],
                res.r,
                res.best,
                d.v_f,
                d.forks,
                rec.queue[n],
                bank.tracker_state().queue(),
                rec.lambda_in[n],
                {
                    let p = bank.tracker_state();
                    p.velocity()[0] - p.diagram().pressure(p.rho()[0])
                },
                rec.vehicles[n],
                bank.tracker_state().vehicles(),
            );
            line.push_str(&format!(",{}", d.variant));
            let vf: String = d
                .variant_free
                .iter()
                .map(|f| if *f { 'F' } else { 'c' })
                .collect();
            let vs: Vec<String> = d.variant_score.iter().map(|x| format!("{x:.0}")).collect();
            line.push_str(&format!(",{vf},{}", vs.join("/")));
            for c in 0..idx.len() {
                line.push_str(&format!(
                    ",{:.4},{:.4},{:.2}",
                    d.observation[c], d.prediction[c], d.innovation[c]
                ));
            }
            for c in &res.components {
                line.push_str(&format!(",{c:.2}"));
            }
            println!("{line}");
        }
    }
}

fn main() {
    let args = parse();
    let settings = settings_with(&args.sets);
    let mut lays = layouts();
    if let Some(names) = &args.layouts {
        lays.retain(|(n, _)| names.contains(n));
    }
    if args.trace.is_some() {
        trace(&args, &settings, &lays);
        return;
    }
    let union = std::sync::Arc::new(Union::new(&lays, Grid::with_dx(L, 2.5)));
    println!(
        "settings: {}",
        serde_json::to_string(&settings).expect("json")
    );
    let mut csv = String::from(
        "scenario,layout,seed,role,dv_alpha,queue_at_onset,effective,bound,max_twin,max_att_after_bound,first_alarm_any\n",
    );
    for &sc in &args.scenarios {
        let t0 = Instant::now();
        // calibration seeds: seed0 .. seed0+calib; evaluation: seed0+10000 ..
        let seeds: Vec<(u64, bool)> = (0..args.calib)
            .map(|i| (args.seed0 + i as u64, true))
            .chain((0..args.runs).map(|i| (args.seed0 + 10_000 + i as u64, false)))
            .collect();
        let results = std::sync::Mutex::new(Vec::<(bool, usize, Outcome)>::new());
        let costs = std::sync::Mutex::new(vec![0.0f64; lays.len()]);
        let plant_cost = std::sync::Mutex::new(0.0f64);
        let next = std::sync::atomic::AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..args.threads.max(1) {
                scope.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(&(seed, calib)) = seeds.get(i) else {
                            break;
                        };
                        let tp = Instant::now();
                        let (twin, att, info) = run_pair(sc, seed, &union, args.sample_dt);
                        *plant_cost.lock().expect("lock") += tp.elapsed().as_secs_f64();
                        let det = run_detectors(
                            &twin,
                            &att,
                            &union,
                            &lays,
                            &settings,
                            info.dt,
                            sc,
                            args.oracle.then_some(info.dv),
                        );
                        let mut res = results.lock().expect("lock");
                        let mut cs = costs.lock().expect("lock");
                        for (li, (tw, at, bound, cost)) in det.into_iter().enumerate() {
                            cs[li] += cost;
                            res.push((
                                calib,
                                li,
                                Outcome {
                                    seed,
                                    twin: tw,
                                    att: at,
                                    bound,
                                    effective: att.effective,
                                    dv: info.dv,
                                    queue_at_onset: att.queue_at_onset,
                                },
                            ));
                        }
                        let _ = info.plant_dt;
                    }
                });
            }
        });
        let results = results.into_inner().expect("lock");
        let costs = costs.into_inner().expect("lock");
        let n_runs = seeds.len();
        println!(
            "\n== {} ({} calibration + {} evaluation seeds, {:.1} s; plant {:.1} ms per case)",
            sc.name(),
            args.calib,
            args.runs,
            t0.elapsed().as_secs_f64(),
            1e3 * plant_cost.into_inner().expect("lock") / n_runs as f64
        );
        println!(
            "{:<15} {:>5} {:>17} {:>7} {:>7} {:>7} {:>6} {:>6} {:>5} {:>7} {:>6}",
            "layout",
            "AUC",
            "detected [Wilson]",
            "d_med",
            "d-bnd",
            "bound",
            "isol",
            "FAR",
            "pre",
            "J",
            "ms/run"
        );
        let alpha = sc.mode_at(T_END);
        for (li, (name, _)) in lays.iter().enumerate() {
            let cal: Vec<&Outcome> = results
                .iter()
                .filter(|(c, l, _)| *c && *l == li)
                .map(|(_, _, o)| o)
                .collect();
            let ev: Vec<&Outcome> = results
                .iter()
                .filter(|(c, l, _)| !*c && *l == li)
                .map(|(_, _, o)| o)
                .collect();
            let mut cal_max: Vec<f64> = cal.iter().map(|o| max_after(&o.twin, WARMUP)).collect();
            cal_max.sort_by(|a, b| b.total_cmp(a));
            let allowed = (0.05 * cal_max.len() as f64).floor() as usize;
            let j = cal_max.get(allowed).copied().unwrap_or(0.0);
            let twin_scores: Vec<f64> = ev.iter().map(|o| max_after(&o.twin, WARMUP)).collect();
            let far = twin_scores.iter().filter(|&&s| s > j).count();
            let observable: Vec<&&Outcome> = ev.iter().filter(|o| o.bound.is_some()).collect();
            let att_scores: Vec<f64> = observable
                .iter()
                .map(|o| max_after(&o.att, o.bound.unwrap_or(0.0)))
                .collect();
            let (mut det, mut pre, mut iso) = (0, 0, 0);
            let (mut delays, mut after_bound, mut bounds) = (vec![], vec![], vec![]);
            for o in &observable {
                let (b, te) = (o.bound.unwrap_or(0.0), o.effective.unwrap_or(0.0));
                bounds.push(b - te);
                match first_above(&o.att, WARMUP, j) {
                    Some((ta, best)) if ta + 1e-9 >= b => {
                        det += 1;
                        delays.push(ta - te);
                        after_bound.push(ta - b);
                        if sc.right_answers().contains(&(best as usize)) {
                            iso += 1;
                        }
                    }
                    Some(_) => pre += 1,
                    None => {}
                }
            }
            let n = observable.len();
            let (lo, hi) = wilson(det, n);
            println!(
                "{:<15} {:>5.3} {:>3}/{:<3} [{:.2},{:.2}] {:>7.1} {:>7.1} {:>7.1} {:>6.2} {:>2}/{:<3} {:>5} {:>7.1} {:>6.1}",
                name,
                auc(&twin_scores, &att_scores),
                det,
                n,
                lo,
                hi,
                median(delays),
                median(after_bound),
                median(bounds),
                if det > 0 {
                    iso as f64 / det as f64
                } else {
                    f64::NAN
                },
                far,
                ev.len(),
                pre,
                j,
                1e3 * costs[li] / n_runs as f64,
            );
            // innovations of the evaluation twins: RMS per channel
            let mut ss: Vec<f64> = vec![];
            let mut cnt = 0u64;
            for o in &ev {
                if ss.is_empty() {
                    ss = vec![0.0; o.twin.innov_ss.len()];
                }
                for (s, v) in ss.iter_mut().zip(&o.twin.innov_ss) {
                    *s += v;
                }
                cnt += o.twin.innov_n;
            }
            let rms: Vec<String> = ss
                .iter()
                .map(|s| format!("{:.2}", (s / cnt.max(1) as f64).sqrt()))
                .collect();
            let vf_rms = (ev
                .iter()
                .map(|o| (o.twin.vf_err - (V_F[alpha] + o.dv[alpha])).powi(2))
                .sum::<f64>()
                / ev.len().max(1) as f64)
                .sqrt();
            println!(
                "{:<15}   twin innovation rms per channel [{}], v_f error rms {:.2} m/s, unobservable {}",
                "",
                rms.join(", "),
                vf_rms,
                ev.len() - n
            );
            for (calib, o) in cal
                .iter()
                .map(|o| (true, o))
                .chain(ev.iter().map(|o| (false, o)))
            {
                csv.push_str(&format!(
                    "{},{},{},{},{:.3},{:.2},{},{},{:.4},{:.4},{}\n",
                    sc.name(),
                    name,
                    o.seed,
                    if calib { "calib" } else { "eval" },
                    o.dv[alpha],
                    o.queue_at_onset,
                    o.effective.map_or(String::new(), |t| format!("{t:.3}")),
                    o.bound.map_or(String::new(), |t| format!("{t:.3}")),
                    max_after(&o.twin, WARMUP),
                    o.bound.map_or(f64::NAN, |b| max_after(&o.att, b)),
                    first_above(&o.att, WARMUP, j)
                        .map_or(String::new(), |(t, b)| format!("{t:.2}:{b}")),
                ));
            }
        }
    }
    if let Some(p) = &args.csv {
        std::fs::write(p, csv).expect("csv");
        println!("per-run rows: {p}");
    }
}
