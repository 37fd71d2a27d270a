//! The ranks of `mpirun` rendering one image (SPEC section 9), over rsmpi.
//!
//! Only built-in reductions are used (`MPI_MIN`, `MPI_PROD`, `MPI_SUM`, `MPI_MAX` on
//! plain numbers), so rsmpi needs no libffi. Every fallible step is followed by an
//! agreement (a reduction of who failed) before the next collective, so one rank's bad
//! file or full memory ends every rank with one `error:` line instead of a hang.

use super::{BrickInput, Mode, Reduce, brick_input, bytes_text, cpu_seconds, peak_rss_bytes, plan};
use crate::CliError;
use crate::args::RenderArgs;
use crate::interrupt::Interrupts;
use crate::progress::{self, Progress};
use crate::render_cmd::{self, Outputs};
use crate::setup;
use mdwt_core::Aabb;
use mdwt_integrator::brick::{self, brick_medium, read_brick};
use mdwt_integrator::{
    BrickMedium, BrickRenderer, Collectives, PixelSums, RenderSettings, Renderer, SampleSet,
    SumsPartMut,
};
use mpi::collective::SystemOperation;
use mpi::datatype::Equivalence;
use mpi::topology::SimpleCommunicator;
use mpi::traits::*;
use serde_json::{Value, json};
use std::cell::Cell;
use std::process::ExitCode;
use std::time::Instant;

/// Elements per MPI call: MPI counts are `int`, and the copies a call needs stay small.
const CALL_ELEMENTS: usize = 1 << 24;

/// How a rank stops early.
enum Stop {
    /// Every rank stops at this agreement; this rank has the message to print.
    Error(CliError),
    /// Every rank stops at this agreement; another rank prints why.
    Quiet,
    /// This rank alone fails, after the last collective (rank 0 writing the outputs).
    Alone(CliError),
}

impl From<CliError> for Stop {
    fn from(e: CliError) -> Self {
        Stop::Alone(e)
    }
}

/// The world communicator, counting what passes through it.
struct Comm {
    world: SimpleCommunicator,
    rank: usize,
    ranks: usize,
    /// Payload bytes this rank contributed to collectives.
    bytes: Cell<u64>,
    /// Seconds this rank spent in collectives (waiting for the others included).
    seconds: Cell<f64>,
}

impl Comm {
    fn new(world: SimpleCommunicator) -> Self {
        Self {
            rank: world.rank() as usize,
            ranks: world.size() as usize,
            world,
            bytes: Cell::new(0),
            seconds: Cell::new(0.0),
        }
    }

    fn count<T>(&self, v: &[T], start: Instant) {
        self.bytes
            .set(self.bytes.get() + std::mem::size_of_val(v) as u64);
        self.seconds
            .set(self.seconds.get() + start.elapsed().as_secs_f64());
    }

    /// `v` reduced by `op` over every rank, in place on every rank.
    fn all_reduce<T: Equivalence + Copy>(&self, v: &mut [T], op: fn() -> SystemOperation) {
        let start = Instant::now();
        if self.ranks > 1 {
            for chunk in v.chunks_mut(CALL_ELEMENTS) {
                let send = chunk.to_vec();
                self.world.all_reduce_into(&send[..], chunk, op());
            }
        }
        self.count(v, start);
    }

    /// `v` summed over every rank into rank 0's `v` (the others' are left as they are).
    fn sum_to_root<T: Equivalence + Copy>(&self, v: &mut [T]) {
        let start = Instant::now();
        if self.ranks > 1 {
            let root = self.world.process_at_rank(0);
            for chunk in v.chunks_mut(CALL_ELEMENTS) {
                if self.rank == 0 {
                    let send = chunk.to_vec();
                    root.reduce_into_root(&send[..], chunk, SystemOperation::sum());
                } else {
                    root.reduce_into(&chunk[..], SystemOperation::sum());
                }
            }
        }
        self.count(v, start);
    }

    /// `r` if it is `Ok` on every rank; else the lowest failing rank's error here and
    /// [`Stop::Quiet`] on the others.
    fn agree<T>(&self, r: Result<T, CliError>) -> Result<T, Stop> {
        self.agree_with(r.map_err(Some))
    }

    /// [`agree`](Self::agree) where `Err(None)` is a failure whose message another
    /// rank has.
    fn agree_with<T>(&self, r: Result<T, Option<CliError>>) -> Result<T, Stop> {
        let mine = match &r {
            Ok(_) => u64::MAX,
            Err(Some(_)) => self.rank as u64,
            Err(None) => u64::MAX - 1,
        };
        let mut v = [mine];
        self.all_reduce(&mut v, SystemOperation::min);
        match (r, v[0]) {
            (Ok(t), u64::MAX) => Ok(t),
            (Err(Some(e)), k) if k == self.rank as u64 => Err(Stop::Error(e)),
            _ => Err(Stop::Quiet),
        }
    }
}

impl Collectives for Comm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn ranks(&self) -> usize {
        self.ranks
    }
    fn all_min(&self, values: &mut [u64]) {
        self.all_reduce(values, SystemOperation::min);
    }
    fn all_product(&self, values: &mut [f32]) {
        self.all_reduce(values, SystemOperation::product);
    }
}

impl Reduce for Comm {
    fn rank(&self) -> usize {
        self.rank
    }
    fn ranks(&self) -> usize {
        self.ranks
    }
    fn min_f64(&self, v: &mut [f64]) {
        self.all_reduce(v, SystemOperation::min);
    }
    fn sum_u64(&self, v: &mut [u64]) {
        self.all_reduce(v, SystemOperation::sum);
    }
}

/// `mdwt render` as one rank of `mpirun`.
pub fn run(a: RenderArgs, mode: Mode) -> Result<ExitCode, CliError> {
    let (universe, _) = mpi::initialize_with_threading(mpi::Threading::Funneled)
        .ok_or_else(|| CliError("MPI could not be initialised".into()))?;
    let comm = Comm::new(universe.world());
    let result = match mode {
        Mode::Samples => samples(&a, &comm),
        Mode::Bricks => bricks(&a, &comm),
    };
    // `universe` finalises MPI when dropped, after every rank's last collective. After
    // an agreed failure the rank with the message prints it before any rank exits:
    // `mpirun` ends the job as soon as one rank exits with an error.
    match result {
        Ok(code) => Ok(code),
        Err(Stop::Error(e)) => {
            eprintln!("error: {}", e.0.replace('\n', " "));
            comm.world.barrier();
            Ok(ExitCode::from(2))
        }
        Err(Stop::Quiet) => {
            comm.world.barrier();
            Ok(ExitCode::from(2))
        }
        Err(Stop::Alone(e)) => Err(e),
    }
}

/// What one rank measured, gathered on rank 0 for `--stats`.
#[derive(Clone, Copy, Default)]
struct RankReport {
    load_seconds: f64,
    build_seconds: f64,
    render_seconds: f64,
    comm_seconds: f64,
    pass_comm_seconds: f64,
    pass_cpu_seconds: f64,
    comm_bytes: f64,
    density_samples: f64,
    null_collisions: f64,
    samples: f64,
    peak_rss_bytes: f64,
    held_voxels: f64,
    held_bytes: f64,
}

const REPORT_FIELDS: usize = 13;

impl RankReport {
    fn to_array(self) -> [f64; REPORT_FIELDS] {
        [
            self.load_seconds,
            self.build_seconds,
            self.render_seconds,
            self.comm_seconds,
            self.comm_bytes,
            self.density_samples,
            self.null_collisions,
            self.samples,
            self.peak_rss_bytes,
            self.held_voxels,
            self.held_bytes,
            self.pass_comm_seconds,
            self.pass_cpu_seconds,
        ]
    }

    fn json(a: &[f64], rank: usize) -> Value {
        json!({
            "rank": rank,
            "load_seconds": a[0],
            "build_seconds": a[1],
            "render_seconds": a[2],
            "comm_seconds": a[3],
            "comm_bytes": a[4] as u64,
            "density_samples": a[5] as u64,
            "null_collisions": a[6] as u64,
            "samples_per_pixel": a[7] as u64,
            "peak_rss_bytes": a[8] as u64,
            "voxels_held": a[9] as u64,
            "volume_bytes_held": a[10] as u64,
            "pass_comm_seconds": a[11],
            "pass_cpu_seconds": a[12],
        })
    }
}

/// Every rank's report on rank 0 (empty elsewhere).
fn gather(comm: &Comm, report: RankReport) -> Vec<[f64; REPORT_FIELDS]> {
    let mine = report.to_array();
    if comm.ranks == 1 {
        return vec![mine];
    }
    let root = comm.world.process_at_rank(0);
    if comm.rank == 0 {
        let mut all = vec![0.0f64; REPORT_FIELDS * comm.ranks];
        root.gather_into_root(&mine[..], &mut all[..]);
        all.chunks_exact(REPORT_FIELDS)
            .map(|c| c.try_into().expect("chunks of REPORT_FIELDS"))
            .collect()
    } else {
        root.gather_into(&mine[..]);
        Vec::new()
    }
}

/// The render settings of `a`, with its layers.
fn settings_of(a: &RenderArgs) -> Result<(render_cmd::Checked, RenderSettings), CliError> {
    let checked = render_cmd::check(a)?;
    let mut settings = setup::settings(&a.volume, &a.view, checked.method)?;
    settings.aovs = mdwt_setup::parse_aovs(&a.aov, mdwt_setup::Naming::Flags)?;
    Ok((checked, settings))
}

/// The sums of every rank added into rank 0's `sums` (sample counts too when
/// `counts`, as for disjoint sample sets).
fn sum_sums(comm: &Comm, sums: &mut PixelSums, counts: bool) {
    sums.clear_untraced();
    for part in sums.parts_mut() {
        match part {
            SumsPartMut::F64(v) => comm.sum_to_root(v),
            SumsPartMut::U32(v) => comm.sum_to_root(v),
            SumsPartMut::U64(v) => comm.sum_to_root(v),
        }
    }
    if counts {
        comm.sum_to_root(sums.sample_counts_mut());
    }
}

/// The control message between passes: whether every rank is done, and the signal
/// (or time limit) that stops them all.
struct Control {
    /// Samples per pixel done over all ranks (samples mode) or on rank 0 (bricks).
    done: u64,
    /// Samples still to do over all ranks.
    remaining: u64,
    /// The largest signal number received on any rank (0: none).
    signal: u64,
    /// Rank 0's time limit has passed.
    timed_out: bool,
    /// The slowest rank's seconds per pass since the last control.
    pass_seconds: f64,
}

fn control(
    comm: &Comm,
    done: u32,
    remaining: u32,
    signal: Option<i32>,
    timed_out: bool,
    pass_seconds: f64,
) -> Control {
    let mut sums = [done as u64, remaining as u64];
    comm.all_reduce(&mut sums, SystemOperation::sum);
    let mut maxes = [
        signal.map_or(0, |s| s as u64),
        u64::from(timed_out),
        (pass_seconds * 1e9) as u64,
    ];
    comm.all_reduce(&mut maxes, SystemOperation::max);
    Control {
        done: sums[0],
        remaining: sums[1],
        signal: maxes[0],
        timed_out: maxes[1] > 0,
        pass_seconds: maxes[2] as f64 * 1e-9,
    }
}

/// Seconds between control messages in `samples` mode: often enough for the time
/// limit, progress and Ctrl-C, rarely enough that ranks seldom wait for each other.
const CONTROL_SECONDS: f64 = 0.25;

/// `--distribute samples`: every rank renders the whole scene's strided share of every
/// pixel's samples; the sums are added on rank 0.
fn samples(a: &RenderArgs, comm: &Comm) -> Result<ExitCode, Stop> {
    let (rank, ranks) = (comm.rank, comm.ranks);
    let (checked, mut settings) = comm.agree(settings_of(a))?;
    let input = comm.agree(setup::scene(&a.volume, &a.view))?;
    (settings.width, settings.height) = setup::image_size(&a.view, &input.scene);
    if rank == 0 && !a.quiet {
        for w in &input.warnings {
            eprintln!("warning: {w}");
        }
    }
    let renderer = Renderer::new(&input.scene, settings)
        .map_err(|e| CliError(format!("{}: {e}", input.label)));
    let mut renderer = comm.agree(renderer)?;
    let interrupts = comm.agree(
        Interrupts::install()
            .map_err(|e| CliError(format!("cannot handle interrupt signals: {e}"))),
    )?;
    let set = comm.agree(
        u32::try_from(ranks)
            .ok()
            .and_then(|p| SampleSet::strided(rank as u32, p))
            .ok_or_else(|| CliError(format!("{ranks} ranks are too many"))),
    )?;
    let spp = a.view.spp;
    let mine = set.count_below(spp);
    let mode = if rank == 0 {
        checked.progress
    } else {
        progress::Mode::None
    };
    let mut progress = Progress::new(spp, mode);
    let (setup_bytes, setup_seconds) = (comm.bytes.get(), comm.seconds.get());
    let setup_cpu = cpu_seconds().unwrap_or(0.0);
    let start = Instant::now();
    let mut passes = 0u64;
    let mut signal = 0;
    {
        let _watcher = interrupts.watch(renderer.abort_handle());
        // Every rank meets the others after the same number of passes (`every`, from
        // the slowest rank's pass time, the same on every rank), whether or not it had
        // samples left: the time limit is kept to within about CONTROL_SECONDS.
        let (mut every, mut since, mut since_start) = (1u64, 0u64, Instant::now());
        loop {
            if renderer.samples_done() < mine && interrupts.received().is_none() {
                renderer.render_pass_of(set, 1);
            }
            passes += 1;
            since += 1;
            if since < every {
                continue;
            }
            let timed_out = rank == 0 && checked.limit.is_some_and(|l| start.elapsed() >= l);
            let c = control(
                comm,
                renderer.samples_done(),
                mine.saturating_sub(renderer.samples_done()),
                interrupts.received(),
                timed_out,
                since_start.elapsed().as_secs_f64() / since as f64,
            );
            progress.update(c.done.min(u32::MAX as u64) as u32, start.elapsed());
            if c.signal > 0 {
                signal = c.signal;
            }
            if c.remaining == 0 || c.signal > 0 || c.timed_out {
                break;
            }
            every = (CONTROL_SECONDS / c.pass_seconds.max(1e-6)).clamp(1.0, 1000.0) as u64;
            (since, since_start) = (0, Instant::now());
        }
    }
    progress.finish();
    let wall = start.elapsed().as_secs_f64();
    let pass_bytes = comm.bytes.get() - setup_bytes;
    let pass_comm_seconds = comm.seconds.get() - setup_seconds;
    let pass_cpu_seconds = cpu_seconds().unwrap_or(0.0) - setup_cpu;
    let reduce_start = (Instant::now(), comm.bytes.get());
    let mut sums = renderer.sums().clone();
    sum_sums(comm, &mut sums, true);
    let reduce = (
        reduce_start.0.elapsed().as_secs_f64(),
        comm.bytes.get() - reduce_start.1,
    );
    let stats = renderer.stats().clone();
    let report = RankReport {
        load_seconds: input.load_seconds,
        build_seconds: stats.build_seconds,
        render_seconds: stats.render_seconds,
        comm_seconds: comm.seconds.get(),
        pass_comm_seconds,
        pass_cpu_seconds,
        comm_bytes: comm.bytes.get() as f64,
        density_samples: stats.density_samples as f64,
        null_collisions: stats.null_collisions as f64,
        samples: stats.spp as f64,
        peak_rss_bytes: peak_rss_bytes().unwrap_or(0) as f64,
        held_voxels: input
            .scene
            .instances
            .iter()
            .map(|i| i.volume.dims().as_u64vec3().element_product() as f64)
            .sum(),
        held_bytes: input
            .scene
            .instances
            .iter()
            .map(|i| i.volume.data_bytes() as f64)
            .sum(),
    };
    let reports = gather(comm, report);
    if rank != 0 {
        return Ok(exit_code(signal));
    }
    comm.agree_root(renderer.set_sums(sums).map_err(CliError::from))?;
    let extra = distributed_stats("samples", ranks, &reports, wall, passes, pass_bytes, reduce);
    let outputs = Outputs {
        background: input.scene.background,
        macrocell: render_cmd::macrocell_sizes(&renderer.stats().macrocell_sizes),
        load_seconds: input.load_seconds,
        extra,
    };
    render_cmd::write_outputs(a, &renderer, &outputs)?;
    Ok(render_cmd::finish(a, &renderer, signal_of(signal)))
}

impl Comm {
    /// A failure on rank 0 after the last collective: reported, not agreed.
    fn agree_root<T>(&self, r: Result<T, CliError>) -> Result<T, Stop> {
        r.map_err(Stop::Alone)
    }
}

fn signal_of(signal: u64) -> Option<i32> {
    (signal > 0).then_some(signal as i32)
}

fn exit_code(signal: u64) -> ExitCode {
    match signal_of(signal) {
        Some(s) => ExitCode::from((128 + s) as u8),
        None => ExitCode::SUCCESS,
    }
}

/// The `--stats` fields of a distributed render: totals over ranks and each rank's
/// report.
fn distributed_stats(
    mode: &str,
    ranks: usize,
    reports: &[[f64; REPORT_FIELDS]],
    wall: f64,
    passes: u64,
    pass_bytes: u64,
    reduce: (f64, u64),
) -> serde_json::Map<String, Value> {
    let total = |i: usize| reports.iter().map(|r| r[i]).sum::<f64>() as u64;
    let mut m = serde_json::Map::new();
    m.insert("distribute".into(), mode.into());
    m.insert("ranks".into(), ranks.into());
    m.insert("density_samples".into(), total(5).into());
    m.insert("null_collisions".into(), total(6).into());
    m.insert("wall_render_seconds".into(), wall.into());
    m.insert("passes".into(), passes.into());
    m.insert(
        "seconds_per_pass".into(),
        (wall / passes.max(1) as f64).into(),
    );
    m.insert(
        "bytes_per_pass_per_rank".into(),
        (pass_bytes / passes.max(1)).into(),
    );
    m.insert("final_reduce_seconds".into(), reduce.0.into());
    m.insert("final_reduce_bytes_per_rank".into(), reduce.1.into());
    m.insert(
        "per_rank".into(),
        reports
            .iter()
            .enumerate()
            .map(|(r, a)| RankReport::json(a, r))
            .collect::<Vec<_>>()
            .into(),
    );
    m
}

/// `--distribute bricks`: every rank holds one brick of each volume; collisions and
/// shadow transmittances meet in two reductions per chunk of every pass.
fn bricks(a: &RenderArgs, comm: &Comm) -> Result<ExitCode, Stop> {
    let (rank, ranks) = (comm.rank, comm.ranks);
    let (checked, mut settings) = comm.agree(settings_of(a))?;
    comm.agree(if settings.method.is_marcher() {
        Err(CliError(format!(
            "--distribute bricks renders the Woodcock methods; {} is a ray marcher, whose \
             front-to-back compositing needs every brick's steps in order (use --distribute \
             samples)",
            settings.method.name()
        )))
    } else {
        Ok(())
    })?;
    let load_start = Instant::now();
    let BrickInput {
        scene,
        mut sources,
        label,
        warnings,
        loaded_whole,
        ..
    } = comm.agree(brick_input(&a.volume, &a.view))?;
    let by_offset = loaded_whole.is_empty();
    (settings.width, settings.height) = setup::image_size(&a.view, &scene);
    if rank == 0 && !a.quiet {
        for w in &warnings {
            eprintln!("warning: {w}");
        }
        if !by_offset {
            eprintln!(
                "note: every rank loads these inputs whole before cutting its bricks: {}. Raw files, uncompressed NIfTI, NRRD with `encoding: raw`, BINARY legacy VTK, appended raw uncompressed VTK XML and manifests of them are read by offset.",
                loaded_whole.join("; ")
            );
        }
    }
    let apron = brick::apron(settings.gradient_shading);
    let mut bricks = Vec::new();
    let mut bounds = Aabb::EMPTY;
    let (mut held_voxels, mut held_bytes, mut whole_voxels, mut whole_bytes) = (0u64, 0, 0, 0);
    for (i, source) in sources.iter_mut().enumerate() {
        let plan = comm.agree_with(plan(source, comm, ranks))?;
        if rank == 0 && !a.quiet {
            for (row, &n) in source.rows.iter().zip(&plan.non_finite) {
                if n > 0 {
                    eprintln!(
                        "warning: channel {}: {n} non-finite voxels carry no medium",
                        row.name()
                    );
                }
            }
        }
        bounds = bounds.union(&source.whole.world_bounds());
        whole_voxels += source.dims().as_u64vec3().element_product();
        whole_bytes += source.data_bytes();
        let b = plan.layout.bricks[rank];
        let medium = if b.is_empty() {
            Ok(None)
        } else {
            let rows: Vec<_> = source.rows.iter().map(|r| r.as_ref()).collect();
            read_brick(&rows, &b, apron, source.whole.spacing)
                .and_then(|v| {
                    brick_medium(
                        std::sync::Arc::new(v),
                        &b,
                        apron,
                        &source.whole,
                        source.macrocell,
                        &source.tfs,
                        source.unit_distance,
                    )
                })
                .map(Some)
                .map_err(|e| CliError(format!("{}: brick {rank}: {e}", source.label)))
        };
        if let Some(medium) = comm.agree(medium)? {
            held_voxels += b.data_voxels(source.dims(), apron);
            held_bytes += b.data_voxels(source.dims(), apron) * source.voxel_bytes();
            bricks.push(BrickMedium {
                instance: i,
                id: (i * ranks + rank) as u64,
                medium,
            });
        }
    }
    let slots = sources.iter().map(|s| s.rows.len()).max().unwrap_or(0);
    let macrocell: Value = match sources.as_slice() {
        [first, rest @ ..] if rest.iter().all(|s| s.macrocell == first.macrocell) => {
            first.macrocell.into()
        }
        _ => sources
            .iter()
            .map(|s| s.macrocell)
            .collect::<Vec<_>>()
            .into(),
    };
    // The whole volumes (of formats loaded whole) and the files go before the render.
    drop(sources);
    let load_seconds = load_start.elapsed().as_secs_f64();
    let renderer = BrickRenderer::new(&scene, bounds, bricks, slots, settings, rank)
        .map_err(|e| CliError(format!("{label}: {e}")));
    let mut renderer = comm.agree(renderer)?;
    let interrupts = comm.agree(
        Interrupts::install()
            .map_err(|e| CliError(format!("cannot handle interrupt signals: {e}"))),
    )?;
    let spp = a.view.spp;
    let mode = if rank == 0 {
        checked.progress
    } else {
        progress::Mode::None
    };
    let mut progress = Progress::new(spp, mode);
    let (setup_bytes, setup_seconds) = (comm.bytes.get(), comm.seconds.get());
    let setup_cpu = cpu_seconds().unwrap_or(0.0);
    let start = Instant::now();
    let mut passes = 0u64;
    let mut signal = 0;
    while renderer.renderer().samples_done() < spp {
        // A pass is never cut short: every rank makes the same collective calls.
        let pass = renderer
            .render_pass(comm)
            .map_err(|e| CliError(format!("{label}: {e}")));
        comm.agree(pass)?;
        passes += 1;
        let done = renderer.renderer().samples_done();
        let timed_out = rank == 0 && checked.limit.is_some_and(|l| start.elapsed() >= l);
        let c = control(
            comm,
            if rank == 0 { done } else { 0 },
            0,
            interrupts.received(),
            timed_out,
            0.0,
        );
        progress.update(done, start.elapsed());
        if c.signal > 0 || c.timed_out {
            signal = c.signal;
            break;
        }
    }
    progress.finish();
    let wall = start.elapsed().as_secs_f64();
    let pass_bytes = comm.bytes.get() - setup_bytes;
    let pass_comm_seconds = comm.seconds.get() - setup_seconds;
    let pass_cpu_seconds = cpu_seconds().unwrap_or(0.0) - setup_cpu;
    let reduce_start = (Instant::now(), comm.bytes.get());
    let mut sums = renderer.renderer().sums().clone();
    sum_sums(comm, &mut sums, false);
    let reduce = (
        reduce_start.0.elapsed().as_secs_f64(),
        comm.bytes.get() - reduce_start.1,
    );
    let stats = renderer.renderer().stats().clone();
    let report = RankReport {
        load_seconds,
        build_seconds: stats.build_seconds,
        render_seconds: stats.render_seconds,
        comm_seconds: comm.seconds.get(),
        pass_comm_seconds,
        pass_cpu_seconds,
        comm_bytes: comm.bytes.get() as f64,
        density_samples: stats.density_samples as f64,
        null_collisions: stats.null_collisions as f64,
        samples: stats.spp as f64,
        peak_rss_bytes: peak_rss_bytes().unwrap_or(0) as f64,
        held_voxels: held_voxels as f64,
        held_bytes: (held_bytes + stats.accel_bytes as u64) as f64,
    };
    let reports = gather(comm, report);
    if rank != 0 {
        return Ok(exit_code(signal));
    }
    let r = renderer.renderer_mut();
    comm.agree_root(r.set_sums(sums).map_err(CliError::from))?;
    let mut extra = distributed_stats("bricks", ranks, &reports, wall, passes, pass_bytes, reduce);
    extra.insert("volume_voxels".into(), whole_voxels.into());
    extra.insert("volume_bytes".into(), whole_bytes.into());
    extra.insert("read_by_offset".into(), by_offset.into());
    if !a.quiet {
        for (k, rep) in reports.iter().enumerate() {
            eprintln!(
                "rank {k}: {:.1}% of the voxels ({} with apron), peak memory {}, {:.2} s render, {:.2} s of it in reductions",
                100.0 * rep[9] / whole_voxels.max(1) as f64,
                bytes_text(rep[10] as u64),
                bytes_text(rep[8] as u64),
                rep[2],
                rep[11]
            );
        }
    }
    let outputs = Outputs {
        background: scene.background,
        macrocell,
        load_seconds,
        extra,
    };
    let r = renderer.renderer();
    render_cmd::write_outputs(a, r, &outputs)?;
    Ok(render_cmd::finish(a, r, signal_of(signal)))
}
