//! The FVPM fidelity at the corners of the impact space (speeds 0.1–300 m/s, angles 1–90°,
//! diameters 10 µm–2 mm): every answer is finite and physical, or a typed failure naming
//! its cause; no NaN reaches a response.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use micro_node::compute::{CampaignOptions, Control, compute, fvpm_campaign};
use protocol::*;

fn request(speed: f64, angle: f64, diameter: f64) -> ClosureRequest {
    ClosureRequest {
        request_id: 1,
        node_id: "local".into(),
        run_id: "stability".into(),
        condition: ImpactCondition {
            speed,
            angle,
            diameter,
        },
        target: MaterialCard::builtin("copper-c1020").unwrap(),
        sediment: SedimentCard::builtin("silica").unwrap(),
        fidelity: Fidelity::Fvpm {
            resolution: 4,
            max_impacts: 1,
            tolerance: 0.05,
            seed: 3,
        },
    }
}

#[test]
fn the_corners_of_the_impact_space_give_finite_answers_or_named_failures() {
    let mut answered = 0;
    for speed in [0.1, 300.0] {
        for angle in [1.0, 90.0] {
            for diameter in [1e-5, 2e-3] {
                let req = request(speed, angle, diameter);
                let at = format!("{speed} m/s {angle}° {diameter} m");
                match fvpm_campaign(
                    &req,
                    &CampaignOptions::default(),
                    None,
                    &Control::default(),
                    &|_| {},
                ) {
                    Ok(r) => {
                        answered += 1;
                        for x in &r.records {
                            assert!(
                                x.restitution_normal.is_finite()
                                    && x.restitution_normal >= 0.0
                                    && (0.0..=1.1).contains(&x.restitution_tangential)
                                    && x.crater_depth.is_finite()
                                    && x.crater_depth >= 0.0
                                    && x.crater_depth < 0.5 * diameter
                                    && x.peak_force.is_finite()
                                    && x.contact_time > 0.0,
                                "{at}: {x:?}"
                            );
                        }
                        // Normal incidence rebounds like a metal: below 1, above 0.
                        if angle == 90.0 {
                            assert!(r.restitution_normal < 1.0, "{at}: {r:?}");
                        }
                    }
                    Err(f) => {
                        assert!(
                            matches!(f, ClosureFailure::SolverFailed { .. }),
                            "{at}: {f}"
                        );
                    }
                }
                // Over the bus: valid values, or a typed failure with NaN (null) values.
                let resp = compute(&req, "local", &Control::default());
                match resp.outcome() {
                    Ok(v) => v.validate().unwrap(),
                    Err(f) => {
                        let text = f.to_string();
                        assert!(
                            text.contains("incubation not over")
                                || text.contains("unphysical")
                                || text.contains("had not left"),
                            "{at}: {text}"
                        );
                        assert!(resp.erosion_rate.is_nan());
                    }
                }
            }
        }
    }
    assert!(answered >= 6, "{answered} of 8 corners answered");
}

#[test]
fn a_cancelled_campaign_is_answered_interrupted_and_its_checkpoint_resumes() {
    let dir = std::env::temp_dir().join(format!("micro-cancel-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut req = request(100.0, 90.0, 1e-4);
    req.fidelity = Fidelity::Fvpm {
        resolution: 4,
        max_impacts: 3,
        tolerance: 0.05,
        seed: 3,
    };
    let ctl = Control {
        checkpoint_dir: Some(dir.clone()),
        ..Control::default()
    };
    // Stop after the first impact: the answer is `interrupted` (retryable), the
    // checkpoint holds that impact, and the retry resumes from it.
    let cancel_after_one = |c: &micro_node::solid::campaign::Campaign| {
        if c.records().len() == 1 {
            ctl.cancel.store(true, std::sync::atomic::Ordering::Relaxed);
        }
    };
    let path = dir.join(micro_node::compute::checkpoint_name(
        &req,
        &CampaignOptions::default(),
    ));
    let e = fvpm_campaign(
        &req,
        &CampaignOptions::default(),
        Some(path.clone()),
        &ctl,
        &cancel_after_one,
    )
    .unwrap_err();
    assert!(
        matches!(e, ClosureFailure::Interrupted { .. }) && e.is_transient(),
        "{e}"
    );
    assert!(path.exists());
    ctl.cancel
        .store(false, std::sync::atomic::Ordering::Relaxed);
    let r = fvpm_campaign(&req, &CampaignOptions::default(), Some(path), &ctl, &|_| {}).unwrap();
    assert_eq!((r.resumed_impacts, r.impacts), (1, 3));
    // The bus answer of the same request, from the same directory, is the finished
    // campaign (nothing left to compute): incubation not over at 3 impacts.
    let resp = compute(&req, "local", &ctl);
    let f = resp.outcome().unwrap_err().to_string();
    assert!(
        f.contains("incubation not over") && f.contains("3 impacts"),
        "{f}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_campaign_too_large_for_the_memory_limit_is_refused_before_it_allocates() {
    // 64 particles per diameter on a 2 mm sphere: ~820,000 particles, ~3.5 GiB. Under a
    // 1 GiB limit the answer is a typed TooLarge at once (no sample is built: well under
    // a second); the count is exactly the sample's (checked at 6 per diameter against
    // the built sample, whose particles the campaign reports).
    let mut req = request(50.0, 90.0, 2e-3);
    req.fidelity = Fidelity::Fvpm {
        resolution: 64,
        max_impacts: 1,
        tolerance: 0.05,
        seed: 1,
    };
    let opts = CampaignOptions {
        max_memory: Some(1 << 30),
        ..CampaignOptions::default()
    };
    let t = std::time::Instant::now();
    match fvpm_campaign(&req, &opts, None, &Control::default(), &|_| {}) {
        Err(ClosureFailure::TooLarge {
            needed_bytes,
            limit_bytes,
            particles,
        }) => {
            assert_eq!(limit_bytes, 1 << 30);
            assert!(
                needed_bytes > 3 << 30 && particles > 800_000,
                "{needed_bytes} {particles}"
            );
        }
        other => panic!("{other:?}"),
    }
    assert!(t.elapsed().as_secs_f64() < 5.0);
    // The estimate counts the sample exactly.
    let mut small = request(50.0, 90.0, 1e-4);
    small.fidelity = Fidelity::Fvpm {
        resolution: 6,
        max_impacts: 1,
        tolerance: 0.05,
        seed: 1,
    };
    let r = fvpm_campaign(
        &small,
        &CampaignOptions::default(),
        None,
        &Control::default(),
        &|_| {},
    );
    let particles = match r {
        Ok(c) => c.particles as u64,
        Err(e) => panic!("{e}"),
    };
    let numerics = micro_node::solid::solver::Numerics {
        coarsening: CampaignOptions::default().coarsening,
        ..Default::default()
    };
    assert_eq!(
        micro_node::solid::solver::sample_particles(
            &numerics,
            6.0,
            CampaignOptions::default().zone_radius
        ),
        particles
    );
    // Sizes read as people write them.
    use micro_node::compute::parse_size;
    assert_eq!(parse_size("8G"), Ok(8 << 30));
    assert_eq!(parse_size("512MiB"), Ok(512 << 20));
    assert_eq!(parse_size("1.5GB"), Ok(3 << 29));
    assert_eq!(parse_size("1024"), Ok(1024));
    assert!(parse_size("8X").is_err() && parse_size("-1G").is_err() && parse_size("").is_err());
}
