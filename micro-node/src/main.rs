//! `micro-node`: serve closure requests, or compute one closure and print it.

use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use micro_node::compute::{Control, compute};
use micro_node::serve::{ServeOptions, serve};
use protocol::ClosureRequest;
use protocol::cli::BusArgs;

#[derive(Parser)]
#[command(
    name = "micro-node",
    version,
    about = "Micro-scale erosion node: restitution and erosion rate of one impact condition"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Serve closure requests addressed to this node until SIGINT/SIGTERM (or idle exit).
    Serve(ServeArgs),
    /// Compute one closure in-process and print it.
    Run(RunArgs),
    /// One FVPM sphere impact on a fresh sample, against Hertz (restitution, contact
    /// time, peak force, crater depth, energy budget).
    Impact(ImpactArgs),
}

#[derive(clap::Args)]
struct ImpactArgs {
    #[command(flatten)]
    condition: protocol::cli::ConditionArgs,
    #[command(flatten)]
    materials: protocol::cli::MaterialArgs,
    /// Solid particles per sediment diameter.
    #[arg(long, default_value_t = 8.0)]
    resolution: f64,
    /// Elastic solid: no yield, no damage, no heating.
    #[arg(long)]
    elastic: bool,
    /// No damage (no particle is removed).
    #[arg(long = "no-damage")]
    no_damage: bool,
    #[command(flatten)]
    solver: micro_node::knobs::SolverArgs,
    /// Sample half-width and depth, sphere radii.
    #[arg(long = "sample-size", default_value_t = 2.0)]
    sample_size: f64,
    /// Damping layer thickness, particle spacings.
    #[arg(long = "damping-layer", default_value_t = 3.0)]
    damping_layer: f64,
    /// Particles this many times coarser outside the fine box (1 = uniform sample).
    #[arg(long, default_value_t = 1)]
    coarsening: usize,
    /// Fine box half-width (beyond the impact zone) and depth, sphere radii.
    #[arg(long = "fine-size", default_value_t = 1.0)]
    fine_size: f64,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn impact(a: ImpactArgs) -> Result<i32> {
    let (target, sediment) = a.materials.cards()?;
    let condition = a
        .condition
        .condition()
        .context("invalid impact condition")?;
    condition
        .validate_for(&target)
        .context("invalid impact condition")?;
    let mut model = if a.elastic {
        micro_node::solid::solver::SolidModel::elastic(&target)
    } else {
        micro_node::solid::solver::SolidModel::of(&target)
    };
    if a.no_damage {
        model.damage = None;
    }
    a.solver.check()?;
    for (flag, v, lo, hi) in [
        ("--sample-size", a.sample_size, 0.5, 20.0),
        ("--damping-layer", a.damping_layer, 0.0, 20.0),
    ] {
        if !(v.is_finite() && (lo..=hi).contains(&v)) {
            bail!("{flag} {v}: must be within {lo}..={hi}");
        }
    }
    let mut numerics = micro_node::solid::solver::Numerics {
        sample_size: a.sample_size,
        damping_layer: a.damping_layer,
        coarsening: a.coarsening,
        fine_size: a.fine_size,
        ..Default::default()
    };
    let contact = a
        .solver
        .apply(&mut model, &mut numerics, &target, &sediment);
    let r = micro_node::solid::impact::single(
        &condition,
        &sediment,
        a.resolution,
        &model,
        numerics,
        contact,
    )
    .context("FVPM impact")?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else {
        println!(
            "{} m/s, {}°, {} m, {} particles per diameter ({} particles, {} steps, {:.1} s):\n  restitution normal     {:.4}\n  restitution tangential {:.4}\n  contact time           {:.4e} s (Hertz {:.4e})\n  peak force             {:.4} N (Hertz {:.4})\n  crater depth           {:.4e} m\n  max temperature        {:.1} K\n  energy: sphere {:.3}, solid kinetic {:.3}, elastic {:.3}, plastic {:.3}, friction {:.3}, dissipated {:.3}, damped {:.3}",
            condition.speed,
            condition.angle,
            condition.diameter,
            a.resolution,
            r.particles,
            r.steps,
            r.wall_time_s,
            r.restitution_normal,
            r.restitution_tangential,
            r.contact_time,
            r.hertz_contact_time,
            r.peak_force,
            r.hertz_peak_force,
            r.crater_depth,
            r.max_temperature,
            r.energy.sphere,
            r.energy.solid_kinetic,
            r.energy.solid_elastic,
            r.energy.plastic,
            r.energy.friction,
            r.energy.dissipated,
            r.energy.damped
        );
    }
    Ok(0)
}

#[derive(clap::Args)]
struct ServeArgs {
    #[command(flatten)]
    bus: BusArgs,
    /// This node's id (unique on the bus).
    #[arg(long = "node-id")]
    node_id: String,
    /// Exit after this many seconds without work (for workers spawned on demand).
    #[arg(long = "idle-exit", value_name = "SECS")]
    idle_exit: Option<f64>,
    /// Directory for FVPM campaign checkpoints (a campaign asked again after a crash
    /// resumes from its own file there).
    #[arg(long = "checkpoint-dir", value_name = "DIR")]
    checkpoint_dir: Option<std::path::PathBuf>,
    /// Heartbeat period, s.
    #[arg(long, default_value_t = 1.0, hide = true)]
    heartbeat: f64,
    /// Seconds to listen for another node's heartbeats under this id before serving
    /// (0: none; the macro-node's pool gives its workers the run's random id).
    #[arg(
        long = "claim-wait",
        value_name = "SECS",
        default_value_t = 2.0,
        hide = true
    )]
    claim_wait: f64,
    /// FVPM: particles this many times coarser outside the fine box (1 = uniform sample).
    #[arg(long, default_value_t = micro_node::compute::CampaignOptions::default().coarsening)]
    coarsening: usize,
    #[command(flatten)]
    solver: micro_node::knobs::SolverArgs,
    /// FVPM: refuse a campaign whose estimated resident memory exceeds this (bytes, or
    /// with K, M, G, T; default: the memory available when the node starts), before
    /// allocating it.
    #[arg(long = "max-memory", value_name = "SIZE", value_parser = micro_node::compute::parse_size)]
    max_memory: Option<u64>,
    /// Hold every request this long before computing it, ms (tests only).
    #[arg(long = "test-delay-ms", default_value_t = 0, hide = true)]
    test_delay_ms: u64,
}

#[derive(clap::Args)]
struct RunArgs {
    #[command(flatten)]
    condition: protocol::cli::ConditionArgs,
    #[command(flatten)]
    materials: protocol::cli::MaterialArgs,
    #[command(flatten)]
    fidelity: protocol::cli::FidelityArgs,
    /// FVPM: elastic solid (no yield, no damage, no heating), the check against Hertz.
    #[arg(long)]
    elastic: bool,
    /// FVPM: checkpoint file, written after every impact; an existing one of the same
    /// campaign is resumed.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<std::path::PathBuf>,
    /// FVPM: radius of the impact zone, sphere radii.
    #[arg(long = "zone-radius", default_value_t = micro_node::compute::CampaignOptions::default().zone_radius)]
    zone_radius: f64,
    /// FVPM: settling between impacts, transit times of the sample depth (0 = velocities
    /// zeroed at once).
    #[arg(long, default_value_t = micro_node::compute::CampaignOptions::default().settle)]
    settle: f64,
    /// FVPM: particles this many times coarser outside a fine box one sphere radius
    /// beyond the impact zone and one radius deep (1 = uniform sample).
    #[arg(long, default_value_t = micro_node::compute::CampaignOptions::default().coarsening)]
    coarsening: usize,
    #[command(flatten)]
    solver: micro_node::knobs::SolverArgs,
    /// FVPM: refuse a campaign whose estimated resident memory exceeds this (bytes, or
    /// with K, M, G, T; default: the memory available when the node starts), before
    /// allocating it.
    #[arg(long = "max-memory", value_name = "SIZE", value_parser = micro_node::compute::parse_size)]
    max_memory: Option<u64>,
    /// Print one JSON object.
    #[arg(long)]
    json: bool,
}

fn run(a: RunArgs) -> Result<i32> {
    let (target, sediment) = a.materials.cards()?;
    let condition = a
        .condition
        .condition()
        .context("invalid impact condition")?;
    let req = ClosureRequest {
        request_id: 0,
        node_id: "local".into(),
        run_id: "local".into(),
        condition,
        target,
        sediment,
        fidelity: a.fidelity.fidelity()?,
    };
    if matches!(req.fidelity, protocol::Fidelity::Fvpm { .. }) {
        return run_fvpm(&a, &req);
    }
    let r = compute(&req, "local", &Control::default());
    if a.json {
        println!("{}", serde_json::to_string_pretty(&r)?);
    } else if let Some(f) = &r.failure {
        eprintln!("micro-node: {f}");
    } else {
        println!(
            "{} m/s, {}°, {} m, {} on {} ({}):\n  restitution normal     {:.4}\n  restitution tangential {:.4}\n  erosion rate           {:.4e} kg/kg ({:.4} mg/kg)",
            condition.speed,
            condition.angle,
            condition.diameter,
            a.materials.sediment,
            a.materials.target,
            req.fidelity.name(),
            r.restitution_normal,
            r.restitution_tangential,
            r.erosion_rate,
            r.erosion_rate * 1e6
        );
    }
    Ok(if r.failure.is_some() { 3 } else { 0 })
}

/// `micro-node run --fidelity fvpm`: the campaign, printed whole (every impact's record
/// in the JSON). Exit 3 when it failed; an incubation that is not over is printed with
/// `steady_state: false` and a warning (the bus answers it as a failure).
fn run_fvpm(a: &RunArgs, req: &ClosureRequest) -> Result<i32> {
    use micro_node::compute::{CampaignOptions, fvpm_campaign, values};
    let opts = CampaignOptions {
        elastic: a.elastic,
        zone_radius: a.zone_radius,
        settle: a.settle,
        coarsening: a.coarsening,
        solver: a.solver,
        max_memory: a.max_memory.or_else(micro_node::compute::available_memory),
    };
    let ctl = Control::default();
    // One progress line per impact on stderr (the bus gets the fraction in heartbeats).
    let show = |c: &micro_node::solid::campaign::Campaign| {
        let n = c.records().len();
        if let Some(x) = c.records().last() {
            let rate = c.rate();
            eprintln!(
                "impact {n}/{}: e_n {:.3}, e_t {:.3}, eroded {:.3e} kg, largest damage {:.3}, rate {:.3e} ± {:.2e} kg/kg{} ({:.1} s)",
                c.spec().max_impacts,
                x.restitution_normal,
                x.restitution_tangential,
                x.eroded_mass,
                x.max_damage,
                rate.erosion_rate,
                rate.erosion_rate_stderr,
                if rate.steady_state {
                    ""
                } else if rate.erosion_begun {
                    " (not steady yet: an upper bound)"
                } else {
                    " (incubating: an upper bound)"
                },
                x.wall_time_s
            );
        }
    };
    let r = match fvpm_campaign(req, &opts, a.checkpoint.clone(), &ctl, &show) {
        Ok(r) => r,
        Err(f) => {
            let resp = protocol::ClosureResponse::failed(req, "local", f.clone(), 0.0);
            if a.json {
                println!("{}", serde_json::to_string_pretty(&resp)?);
            }
            eprintln!("micro-node: {f}");
            return Ok(3);
        }
    };
    let warning = values(&r, !a.elastic).err().map(|f| f.to_string());
    if let Some(w) = &warning {
        eprintln!("micro-node: warning: {w}");
    }
    let c = req.condition;
    if a.json {
        let mut v = serde_json::to_value(&r)?;
        let o = v.as_object_mut().context("campaign JSON is an object")?;
        o.insert("condition".into(), serde_json::to_value(c)?);
        o.insert("fidelity".into(), serde_json::to_value(req.fidelity)?);
        o.insert("elastic".into(), a.elastic.into());
        o.insert(
            "solver".into(),
            micro_node::compute::solver_line(&opts, req).into(),
        );
        o.insert("warning".into(), warning.into());
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} m/s, {}°, {} m, fvpm{} ({} impacts, {} particles, {:.1} s):\n  restitution normal     {:.4} ± {:.4}\n  restitution tangential {:.4} ± {:.4}\n  erosion rate           {:.4e} ± {:.2e} kg/kg{}\n  incubation             {} impacts, {:.4e} kg\n  first impact           contact {:.4e} s (Hertz {:.4e}), peak force {:.4} N (Hertz {:.4}), crater {:.4e} m",
            c.speed,
            c.angle,
            c.diameter,
            if a.elastic { ", elastic" } else { "" },
            r.impacts,
            r.particles,
            r.wall_time_s,
            r.restitution_normal,
            r.restitution_normal_stderr,
            r.restitution_tangential,
            r.restitution_tangential_stderr,
            r.rate.erosion_rate,
            r.rate.erosion_rate_stderr,
            if r.rate.steady_state {
                ""
            } else if r.rate.erosion_begun {
                " (not steady: an upper bound)"
            } else {
                " (nothing eroded yet: an upper bound)"
            },
            r.rate.incubation_impacts,
            r.rate.incubation_mass,
            r.contact_time,
            r.hertz_contact_time,
            r.peak_force,
            r.hertz_peak_force,
            r.crater_depth
        );
    }
    Ok(0)
}

fn serve_cmd(a: ServeArgs) -> Result<i32> {
    let topics = a.bus.topics()?;
    protocol::topics::check_name("node id", &a.node_id)?;
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("installing signal handlers")?;
    }
    let transport =
        protocol::transport::open(&a.bus.transport_config(&format!("micro-{}", a.node_id)))
            .with_context(|| format!("opening the {} transport", a.bus.transport))?;
    let mut opts = ServeOptions::new(&a.node_id);
    if let Some(s) = a.idle_exit {
        if !(s.is_finite() && s >= 0.0) {
            bail!("--idle-exit {s}: must be a number of seconds >= 0");
        }
        opts.idle_exit = Some(Duration::from_secs_f64(s));
    }
    if !(a.heartbeat.is_finite() && a.heartbeat > 0.0) {
        bail!("--heartbeat {}: must be > 0", a.heartbeat);
    }
    opts.heartbeat = Duration::from_secs_f64(a.heartbeat);
    if !(a.claim_wait.is_finite() && a.claim_wait >= 0.0) {
        bail!(
            "--claim-wait {}: must be a number of seconds >= 0",
            a.claim_wait
        );
    }
    opts.claim_wait = Duration::from_secs_f64(a.claim_wait);
    opts.test_delay_ms = a.test_delay_ms;
    if let Some(d) = &a.checkpoint_dir {
        std::fs::create_dir_all(d).with_context(|| format!("--checkpoint-dir {}", d.display()))?;
    }
    opts.checkpoint_dir = a.checkpoint_dir;
    a.solver.check()?;
    opts.campaign.solver = a.solver;
    opts.campaign.coarsening = a.coarsening;
    opts.campaign.max_memory = a.max_memory.or_else(micro_node::compute::available_memory);
    serve(transport, &topics, &opts, stop).context("serving")?;
    Ok(0)
}

fn main() {
    protocol::cli::quiet_broken_pipe();
    protocol::cli::init_logging(
        "info,zenoh=warn,zenoh_transport=warn,zenoh::net::runtime::orchestrator=error,zenoh_transport::unicast=off",
    );
    let cli = Cli::parse();
    let r = match cli.cmd {
        Cmd::Serve(a) => serve_cmd(a),
        Cmd::Run(a) => run(a),
        Cmd::Impact(a) => impact(a),
    };
    match r {
        Ok(code) => std::process::exit(code),
        Err(e) => {
            eprintln!("micro-node: {e:#}");
            std::process::exit(2);
        }
    }
}
