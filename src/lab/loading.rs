//! The shared loading machine: two platens closing at a constant rate on a specimen, optional
//! confining pressure on its sides, recording until a post-peak drop or a strain limit.

use crate::model::contact_law::CrackMode;
use crate::model::Model;
use crate::solver::boundary::{gauge, outline_points, End, OutlinePoint, Platen, Pressure};
use crate::solver::implicit::Stiffness;
use crate::solver::Solver;
use crate::specimen::geometry::Vec2;
use serde::{Deserialize, Serialize};

/// Platen stiffness relative to the stiffest contact type (steel against rock).
const PLATEN_STIFFNESS_FACTOR: f64 = 2.0;
/// Unbalanced-force ratio taken as equilibrium while applying the confinement.
const EQUILIBRIUM_TOL: f64 = 1e-3;
/// Steps over which the platens reach their full speed from rest.
const RAMP_STEPS: f64 = 500.0;
/// Confinement: steps of the pressure ramp, the most steps to reach equilibrium, and the
/// servo's time constant (steps) with the modulus it assumes to convert stress to travel.
const CONFINEMENT_RAMP_STEPS: f64 = 2000.0;
const CONFINEMENT_MAX_STEPS: u64 = 50_000;
const SERVO_STEPS: f64 = 300.0;
const SERVO_MODULUS: f64 = 50e9;
/// Steps after the time steps start from rest before a maximum can count as the peak: the
/// platens accelerate and the servo settles (from the pre-load's motion they need none).
const SETTLE_STEPS: f64 = 4.0 * RAMP_STEPS;
/// Most steps of the loading stage, whatever the strain reached (a disc that fell apart
/// carries no load and would otherwise creep on at the servo's slowest speed).
const MAX_LOADING_STEPS: u64 = 150_000;
/// Fraction of the gap to the wanted speed the equilibrium servo closes per sample.
const SERVO_SMOOTHING: f64 = 0.2;
/// Fastest platen speed of the servo (while the sample is far inside equilibrium): the
/// nominal rate. From a pre-load at rest the servo ran at up to 4× between crack bursts, and
/// the confined peaks lost their rate independence (σ3 = 10 MPa: 336 MPa, 306 at half the
/// rate; 309 and 312 capped at 1×, with 3 % more steps).
const MAX_SPEED: f64 = 1.0;
/// Slowest platen speed of the equilibrium servo, as a fraction of full speed.
const MIN_SPEED: f64 = 0.02;

/// The implicit pre-load ([`preload`]): axial strain per increment, how often one that
/// cracks a contact is halved, the unbalanced ratio each increment is solved to (a hundredth
/// of the servo's), the most iterations per increment and the most increments.
const PRELOAD_STRAIN: f64 = 1e-4;
const PRELOAD_HALVINGS: u32 = 4;
const PRELOAD_TOL: f64 = 5e-6;
const PRELOAD_ITERATIONS: usize = 200;
const MAX_PRELOAD_INCREMENTS: usize = 200;
/// Confinement at rest ([`confine_at_rest`]): the most platen positions tried, and how close
/// their stress must come to the side pressure.
const CONFINEMENT_SECANTS: usize = 20;
const CONFINEMENT_TOL: f64 = 1e-3;

/// Fall of the load below its peak (in deviatoric stress) that marks a compression
/// specimen's failure, after which the peak stays: the strength is the load at failure, as a
/// laboratory takes it. A specimen has also failed once it has dilated past its volume at the
/// start of axial loading while its load is below the peak: a shear band has formed. After
/// failure, the small-displacement contacts lock the fragments again and the load can climb
/// back past the peak: a confined band under σ3 = 20 MPa fell 3 %, dilated past zero and then
/// carried 14 % more than at failure (default model), and a failed column whose ends platen
/// friction grips carried 630 MPa against 201 at failure (8 mm grains, μ = 0.3). A
/// quasi-static pre-peak record falls at most 1.1 % (the default UCS and σ3 = 20 MPa tests);
/// a crack burst before the peak under σ3 = 5 MPa fell 2.3 % and compacted on. The discs keep
/// their largest load: a Brazilian disc falls 8 % at local cracking under a platen before it
/// splits.
pub const FAILURE_DROP: f64 = 0.05;

/// Loading-machine settings shared by all platen tests.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Loading {
    /// Nominal platen closing rate: axial strain per step (both platens together); the
    /// equilibrium servo runs the platens at MIN_SPEED to MAX_SPEED times this.
    pub strain_per_step: f64,
    /// Stop once the load falls below this fraction of the peak...
    pub stop_fraction: f64,
    /// ...or once the axial strain exceeds this multiple of the strain at peak (a residual
    /// plateau is reached).
    pub post_peak_strain: f64,
    /// Stop at this axial strain whatever happens.
    pub max_strain: f64,
    /// Once the load falls this fraction below the peak (in deviatoric stress), or below it at
    /// all with the specimen dilated past its starting volume, the specimen has failed and the
    /// peak stays where it was; 0: the largest stress is the peak.
    pub failure_drop: f64,
    /// Record a sample every this many steps.
    pub sample_every: u64,
    /// Unbalanced-force ratio the servo holds: the platens slow down when the sample is
    /// further from equilibrium and speed up when it is closer. Halving it and the rate halves
    /// the loading velocity everywhere (the quasi-static check).
    pub equilibrium_ratio: f64,
    /// Stop at failure (with `failure_drop` > 0): every property and curve a targets file
    /// asks of a compression test is measured up to its peak, and the post-peak record is a
    /// fifth to a third of the steps.
    pub stop_at_failure: bool,
}

impl Default for Loading {
    fn default() -> Self {
        Self {
            strain_per_step: 5e-7,
            stop_fraction: 0.7,
            post_peak_strain: 1.5,
            max_strain: 0.012,
            failure_drop: 0.0,
            sample_every: 10,
            equilibrium_ratio: 5e-4,
            stop_at_failure: false,
        }
    }
}

impl Loading {
    /// These settings with the peak taken at failure ([`FAILURE_DROP`]): the strength of the
    /// compression tests (ucs, biaxial, envelope, permeability).
    pub fn to_failure(&self) -> Loading {
        Loading {
            failure_drop: FAILURE_DROP,
            ..self.clone()
        }
    }

    /// These settings ending at failure: what a targets file asks of a compression test.
    pub fn up_to_failure(&self) -> Loading {
        Loading {
            stop_at_failure: true,
            ..self.clone()
        }
    }
}

/// One recorded state of a platen test. Compression positive for stresses and strains.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct Sample {
    pub step: u64,
    pub axial_strain: f64,
    pub lateral_strain: f64,
    pub volumetric_strain: f64,
    /// Platen force per unit thickness (N/m).
    pub force: f64,
    /// Axial stress: force over the loaded width (Pa).
    pub axial_stress: f64,
    pub tensile_cracks: usize,
    pub shear_cracks: usize,
    pub mixed_cracks: usize,
    pub unbalanced: f64,
}

/// A crack with the axial stress at which it formed.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct CrackRecord {
    pub contact: usize,
    pub mode: CrackMode,
    pub step: u64,
    pub axial_stress: f64,
}

/// What a platen test produced.
pub struct Record {
    pub samples: Vec<Sample>,
    pub cracks: Vec<CrackRecord>,
    /// Final state, for pictures and files.
    pub solver: Solver,
    /// Index of the peak sample.
    pub peak: usize,
    pub stop: StopReason,
}

/// Why a platen test ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// The specimen failed and only its record up to the peak was wanted.
    Failed,
    /// The load fell below the stop fraction of the peak.
    Dropped,
    /// The strain passed the post-peak allowance on a residual plateau.
    Plateau,
    StrainLimit,
    StepLimit,
}

impl Record {
    pub fn peak_sample(&self) -> &Sample {
        &self.samples[self.peak]
    }
}

/// The machine's two platens on `model`, as stiff as steel against the stiffest contact,
/// with the model's platen friction.
pub fn platens(model: &Model) -> Vec<Platen> {
    let k = PLATEN_STIFFNESS_FACTOR * model.laws.iter().map(|l| l.kn).fold(0.0, f64::max);
    let mu = model.physics.platen_friction;
    vec![
        Platen::new(model, End::Top, k, mu),
        Platen::new(model, End::Bottom, k, mu),
    ]
}

/// Runs the machine on `model`. `width` is the loaded width that turns force into stress,
/// `height` the gauge length; `confinement` (Pa) acts on the sides (rectangles only).
pub fn run(model: Model, loading: &Loading, width: f64, height: f64, confinement: f64) -> Record {
    run_observed(model, loading, width, height, confinement, |_, _| {})
}

/// [`run`], calling `observe` with the solver and each new sample (measurements that ride
/// along the loading path, such as permeability, and may act back on the model, such as the
/// pore pressure they find).
pub fn run_observed(
    model: Model,
    loading: &Loading,
    width: f64,
    height: f64,
    confinement: f64,
    mut observe: impl FnMut(&mut Solver, &Sample),
) -> Record {
    let rate = loading.strain_per_step * height;
    let (mut solver, gauges, mut stiffness) = mounted(model, width, height, confinement, rate);
    let mut samples: Vec<Sample> = Vec::new();
    let mut cracks = Cracks::new(&solver);
    // No maximum of the pre-load counts as a peak: it rises to the first microcrack.
    let mut peak = Peak {
        index: 0,
        stress: 0.0,
        failed: false,
        settled_after: f64::INFINITY,
    };
    // One reading: the sample is pushed, observed and judged; why the test stops, if it does.
    let mut read = |solver: &mut Solver, cracks: &Cracks, force: f64, peak: &mut Peak| {
        let (axial, lateral) = gauges.strains(solver);
        samples.push(Sample {
            step: solver.steps,
            axial_strain: axial,
            lateral_strain: lateral,
            volumetric_strain: axial + lateral,
            force,
            axial_stress: force / width,
            tensile_cracks: cracks.counts[0],
            shear_cracks: cracks.counts[1],
            mixed_cracks: cracks.counts[2],
            unbalanced: solver.unbalanced_ratio(),
        });
        observe(solver, &samples[samples.len() - 1]);
        peak.stop(loading, &samples, confinement)
    };
    let mut stop = None;
    let mut tangent = None;
    if let Some(stiffness) = &mut stiffness {
        tangent = preload(&mut solver, stiffness, height, |solver| {
            let force = platen_force(solver);
            stop = read(solver, &cracks, force, &mut peak);
            stop.is_none()
        });
    }
    // The time steps go on moving as the pre-load left off, at full speed. From rest the
    // platens accelerate smoothly: a sudden start sends a stress wave through the sample, and
    // its ringing, which local damping takes thousands of steps to calm, held the servo
    // below full speed long after and moved the confined peaks off their quasi-static values.
    let (ramp_steps, settle_steps) = match tangent {
        Some(t) => {
            solver.start_moving(t.into_iter().map(|d| d * rate));
            (1.0, 0.0)
        }
        None => (RAMP_STEPS, SETTLE_STEPS),
    };
    peak.settled_after = solver.steps as f64 + settle_steps;
    let mut speed = 1.0;
    let mut force_sum = 0.0;
    let steps = if stop.is_none() { MAX_LOADING_STEPS } else { 0 };
    for k in 1..=steps {
        let ramp = (k as f64 / ramp_steps).min(1.0);
        for p in &mut solver.platens {
            p.advance += 0.5 * rate * ramp * speed;
        }
        solver.step();
        let now = platen_force(&solver);
        force_sum += now;
        cracks.hear(&solver, now / width);
        if !k.is_multiple_of(loading.sample_every) {
            continue;
        }
        // The sample's load is the mean over its interval: the platen force carries the
        // sample's vibrations, and the peak of a noisy record would be biased upwards.
        let force = force_sum / loading.sample_every as f64;
        force_sum = 0.0;
        if k as f64 > ramp_steps {
            // Low-pass: a speed that jumps with every reading would itself shake the sample.
            let wanted =
                (loading.equilibrium_ratio / solver.unbalanced_ratio()).clamp(MIN_SPEED, MAX_SPEED);
            speed += SERVO_SMOOTHING * (wanted - speed);
        }
        stop = read(&mut solver, &cracks, force, &mut peak);
        if stop.is_some() {
            break;
        }
    }
    Record {
        samples,
        cracks: cracks.records,
        solver,
        peak: peak.index,
        stop: stop.unwrap_or(StopReason::StepLimit),
    }
}

/// The loading stage before the first microcrack, without time steps: the platens close by
/// [`PRELOAD_STRAIN`] at a time and the specimen is brought to equilibrium there
/// ([`Solver::equilibrate`]); an increment that would crack a contact is halved, down to
/// [`PRELOAD_HALVINGS`] times, and the time steps take over from the last state at rest,
/// the first microcrack just ahead of them. `reading` takes the starting state and each
/// equilibrium state and says whether to go on. Returns how far each degree of freedom moved
/// per unit of platen closure over the last increment taken (the tangent the time steps go
/// on along), None where none was.
fn preload(
    solver: &mut Solver,
    stiffness: &mut Stiffness,
    height: f64,
    mut reading: impl FnMut(&mut Solver) -> bool,
) -> Option<Vec<f64>> {
    // The state loading starts from, at rest: the record's origin.
    solver.compute_forces();
    if !reading(solver) {
        return None;
    }
    let mut tangent = None;
    let mut increment = PRELOAD_STRAIN * height;
    let mut halvings = 0;
    for _ in 0..MAX_PRELOAD_INCREMENTS {
        let before = solver.save();
        for p in &mut solver.platens {
            p.advance += 0.5 * increment;
        }
        if !solver.equilibrate(stiffness, PRELOAD_TOL, PRELOAD_ITERATIONS) {
            solver.restore(before);
            if halvings == PRELOAD_HALVINGS {
                return tangent;
            }
            (increment, halvings) = (0.5 * increment, halvings + 1);
            continue;
        }
        let moved = solver
            .q
            .iter()
            .zip(before.q())
            .map(|(q, q0)| (q - q0) / increment);
        tangent = Some(moved.collect());
        if !reading(solver) {
            return tangent;
        }
    }
    tangent
}

/// The hydrostatic state `p` without time steps: the side pressure at once, the platens
/// moved (secants on their stress) until they carry it too; false, the solver as it was, if
/// that cracks a contact or does not converge.
fn confine_at_rest(
    solver: &mut Solver,
    stiffness: &mut Stiffness,
    p: f64,
    width: f64,
    height: f64,
) -> bool {
    let before = solver.save();
    let mut last: Option<(f64, f64)> = None;
    let mut advance = 0.0;
    for _ in 0..CONFINEMENT_SECANTS {
        // Each platen position is tried from rest, not from the last trial: back from a
        // trial past the pressure the iteration crawled (the LdB fit at σ3 = 20 MPa: 1.6 %
        // out of balance after 200 iterations, where from rest 4 reach equilibrium).
        solver.restore(before.clone());
        solver.pressures[0].magnitude = p;
        for pl in &mut solver.platens {
            pl.advance = 0.5 * advance;
        }
        if !solver.equilibrate(stiffness, PRELOAD_TOL, PRELOAD_ITERATIONS) {
            break;
        }
        let now = platen_force(solver) / width;
        if (p - now).abs() < CONFINEMENT_TOL * p {
            return true;
        }
        let slope = match last {
            Some((a, s)) if advance != a => (now - s) / (advance - a),
            _ => SERVO_MODULUS / height,
        };
        last = Some((advance, now));
        advance += (p - now) / slope;
    }
    solver.restore(before);
    false
}

/// The load the machine's two platens carry: their mean force (N per m of thickness).
fn platen_force(solver: &Solver) -> f64 {
    0.5 * (solver.platens[0].force + solver.platens[1].force)
}

/// `model` in the machine: between its platens, its sides under `confinement` (at rest, or
/// else applied at the platens' `rate`), and its gauges zeroed there, where loading starts;
/// with its initial stiffness where the time steps need not take it from rest.
fn mounted(
    model: Model,
    width: f64,
    height: f64,
    confinement: f64,
    rate: f64,
) -> (Solver, Gauges, Option<Stiffness>) {
    let platens = platens(&model);
    let left = outline_points(&model, |_, n| n.x < -0.9);
    let right = outline_points(&model, |_, n| n.x > 0.9);
    let sides: Vec<OutlinePoint> = left.iter().chain(right.iter()).copied().collect();
    let pressures = vec![Pressure {
        points: sides,
        magnitude: confinement,
    }];
    let mut solver = Solver::new(model, platens, pressures);
    let mut stiffness = Stiffness::of_intact(&solver);
    if confinement > 0.0
        && !stiffness
            .as_mut()
            .is_some_and(|k| confine_at_rest(&mut solver, k, confinement, width, height))
    {
        apply_confinement(&mut solver, confinement, width, height, rate);
    }
    let gauges = Gauges::zeroed(left, right, width, height, &solver);
    (solver, gauges, stiffness)
}

/// The strain gauges, zeroed where loading starts: the platens' points for the axial
/// strain, the side points for the lateral.
struct Gauges {
    left: Vec<OutlinePoint>,
    right: Vec<OutlinePoint>,
    width: f64,
    height: f64,
    axial0: f64,
    lateral0: f64,
}

impl Gauges {
    fn zeroed(
        left: Vec<OutlinePoint>,
        right: Vec<OutlinePoint>,
        width: f64,
        height: f64,
        solver: &Solver,
    ) -> Self {
        let mut g = Gauges {
            left,
            right,
            width,
            height,
            axial0: 0.0,
            lateral0: 0.0,
        };
        (g.axial0, g.lateral0) = (g.axial(solver), g.lateral(solver));
        g
    }

    fn axial(&self, s: &Solver) -> f64 {
        gauge(&s.platens[0].points, &s.u, End::Top.outward())
            + gauge(&s.platens[1].points, &s.u, End::Bottom.outward())
    }

    fn lateral(&self, s: &Solver) -> f64 {
        if self.left.is_empty() {
            0.0
        } else {
            gauge(&self.left, &s.u, Vec2::new(-1.0, 0.0))
                + gauge(&self.right, &s.u, Vec2::new(1.0, 0.0))
        }
    }

    /// Axial and lateral strain now, compression positive.
    fn strains(&self, s: &Solver) -> (f64, f64) {
        let axial = -(self.axial(s) - self.axial0) / self.height;
        let lateral = if self.width > 0.0 {
            -(self.lateral(s) - self.lateral0) / self.width
        } else {
            0.0
        };
        (axial, lateral)
    }
}

/// The cracks heard so far (each once, when it first cracked) and the cracks of each mode
/// as their breakage settled them.
struct Cracks {
    records: Vec<CrackRecord>,
    counts: [usize; 3],
    seen: usize,
}

impl Cracks {
    fn new(solver: &Solver) -> Self {
        Cracks {
            records: Vec::new(),
            counts: [0; 3],
            seen: solver.cracks.len(),
        }
    }

    /// The cracks of the solver's last step, at axial stress `stress`.
    fn hear(&mut self, solver: &Solver, stress: f64) {
        let slot = |m: CrackMode| match m {
            CrackMode::Tensile => 0,
            CrackMode::Shear => 1,
            _ => 2,
        };
        for c in &solver.cracks[self.seen..] {
            self.counts[slot(c.mode)] += 1;
            if c.previous != CrackMode::Intact {
                // Its mode settled at breakage: counted anew, heard when it first cracked.
                self.counts[slot(c.previous)] -= 1;
                continue;
            }
            self.records.push(CrackRecord {
                contact: c.contact,
                mode: c.mode,
                step: solver.steps,
                axial_stress: stress,
            });
        }
        self.seen = solver.cracks.len();
    }
}

/// The peak so far (its sample and stress) and whether the specimen has failed.
struct Peak {
    index: usize,
    stress: f64,
    failed: bool,
    /// Nothing counts as a peak while the platens accelerate and the servo settles: before
    /// this step.
    settled_after: f64,
}

impl Peak {
    /// Takes the newest of `samples` into account; why the test stops there, if it does.
    fn stop(
        &mut self,
        loading: &Loading,
        samples: &[Sample],
        confinement: f64,
    ) -> Option<StopReason> {
        let last = &samples[samples.len() - 1];
        let (stress, axial) = (last.axial_stress, last.axial_strain);
        if !self.failed && stress > self.stress {
            (self.index, self.stress) = (samples.len() - 1, stress);
        }
        let peak_strain = samples[self.index].axial_strain;
        let loaded = samples[self.index].step as f64 > self.settled_after;
        let deviatoric = (stress - confinement) / (self.stress - confinement);
        self.failed |= loading.failure_drop > 0.0
            && loaded
            && (deviatoric < 1.0 - loading.failure_drop
                || (last.volumetric_strain < 0.0 && deviatoric < 1.0));
        // The drop counts in deviatoric stress: a confined residual keeps most of σ3.
        let dropped =
            loaded && stress - confinement < loading.stop_fraction * (self.stress - confinement);
        let plateau = loaded && axial > loading.post_peak_strain * peak_strain;
        if self.failed && loading.stop_at_failure {
            Some(StopReason::Failed)
        } else if dropped {
            Some(StopReason::Dropped)
        } else if plateau {
            Some(StopReason::Plateau)
        } else if axial > loading.max_strain {
            Some(StopReason::StrainLimit)
        } else {
            None
        }
    }
}

/// Brings the specimen to the hydrostatic state `p`: the side pressure ramps up while the
/// platens follow under a slow servo, then both hold until equilibrium.
fn apply_confinement(solver: &mut Solver, p: f64, width: f64, height: f64, max_rate: f64) {
    for k in 0..CONFINEMENT_MAX_STEPS {
        let target = p * (k as f64 / CONFINEMENT_RAMP_STEPS).min(1.0);
        solver.pressures[0].magnitude = target;
        solver.step();
        let stress = platen_force(solver) / width;
        // The servo closes the stress gap over SERVO_STEPS, slower than the sample's own
        // response, so it neither overshoots nor oscillates.
        let advance =
            ((target - stress) * height / (SERVO_MODULUS * SERVO_STEPS)).clamp(-max_rate, max_rate);
        for pl in &mut solver.platens {
            pl.advance += 0.5 * advance;
        }
        if k as f64 > CONFINEMENT_RAMP_STEPS
            && solver.steps.is_multiple_of(20)
            && (p - stress).abs() < 0.01 * p
            && solver.unbalanced_ratio() < EQUILIBRIUM_TOL
        {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lab::LabSetup;

    /// The largest unbalanced ratio over `steps` time steps at the full nominal rate, from the
    /// default specimen (8 mm grains, bonds too strong to crack) after three increments of
    /// the pre-load, set moving along its tangent or left at rest.
    fn imbalance_after_preload(moving: bool, steps: u64) -> f64 {
        let mut setup = LabSetup {
            grain_size: 8e-3,
            ..LabSetup::default()
        };
        setup.params.contact.tensile_mpa = 1000.0;
        let (w, h) = (setup.rect_width, setup.rect_height);
        let rate = Loading::default().strain_per_step * h;
        let (mut solver, _, stiffness) = mounted(setup.model(setup.rectangle()), w, h, 0.0, rate);
        let mut readings = 0;
        let tangent = preload(&mut solver, &mut stiffness.expect("intact"), h, |_| {
            readings += 1;
            readings <= 3
        })
        .expect("increments taken");
        if moving {
            solver.start_moving(tangent.into_iter().map(|d| d * rate));
        }
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            for p in &mut solver.platens {
                p.advance += 0.5 * rate;
            }
            solver.step();
            worst = worst.max(solver.unbalanced_ratio());
        }
        worst
    }

    #[test]
    fn the_time_steps_go_on_from_the_preload_in_balance() {
        let moving = imbalance_after_preload(true, 300);
        let at_rest = imbalance_after_preload(false, 300);
        assert!(moving < 1e-5, "{moving}");
        assert!(at_rest > 100.0 * moving, "{at_rest}");
    }
}
