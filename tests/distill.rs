//! `train.distill_from` on the synthetic world: a student distilled from a trained run logs
//! `L_KD` at every iteration (its sampled rollout runs from the first), on two workers, and
//! repeats exactly from its seed; a teacher that is not there, or one that reads other inputs,
//! is refused by name before the run folder exists. On the real data (when present), the
//! published R2R ensemble distils into one agent.

mod common;
use common::*;
use std::path::Path;

/// A tiny config in its own folder `dir/name` that distils from `teachers`.
fn student_config(dir: &Path, name: &str, teachers: &[&Path]) -> String {
    let sub = dir.join(name);
    std::fs::create_dir_all(&sub).unwrap();
    let list: Vec<String> = teachers.iter().map(|t| format!("{:?}", s(t))).collect();
    tiny_config(
        &sub,
        &format!("workers = 2\ndistill_from = [{}]", list.join(", ")),
    )
}

#[test]
fn a_distilled_run_logs_l_kd_repeats_and_refuses_bad_teachers() {
    let dir = tempfile::tempdir().unwrap();
    let (_, teacher) = trained_tiny(dir.path());
    let cfg = student_config(dir.path(), "student", &[&teacher, &teacher]);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    ok(&["train", "--config", &cfg, "--out", s(&a)]);
    let log = log_without_time(&a);
    let iters: Vec<&serde_json::Value> = log.iter().filter(|l| l["loss"].is_object()).collect();
    assert_eq!(iters.len(), 4, "{log:?}");
    for l in &iters {
        let kd = l["loss"]["distill"].as_f64().unwrap_or(f64::NAN);
        assert!(kd.is_finite() && kd > 0.0, "L_KD is logged: {l}");
    }
    ok(&["train", "--config", &cfg, "--out", s(&b)]);
    assert_eq!(
        log_without_time(&b),
        log,
        "a distilled run repeats from its seed"
    );

    let missing = dir.path().join("missing.bpk");
    let cfg = student_config(dir.path(), "missing", &[&missing]);
    let out = dir.path().join("c");
    fails(
        &["train", "--config", &cfg, "--out", s(&out)],
        &["train.distill_from", "missing.bpk", "no such checkpoint"],
    );
    assert!(!out.exists(), "no run folder is left behind");

    // A teacher whose run config reads other inputs (another step budget).
    let other = dir.path().join("other");
    std::fs::create_dir_all(&other).unwrap();
    std::fs::copy(&teacher, other.join("best.bpk")).unwrap();
    let conf = std::fs::read_to_string(teacher.with_file_name("config.toml")).unwrap();
    assert!(conf.contains("max_steps = 6"), "{conf}");
    std::fs::write(
        other.join("config.toml"),
        conf.replace("max_steps = 6", "max_steps = 7"),
    )
    .unwrap();
    let cfg = student_config(dir.path(), "other_inputs", &[&other.join("best.bpk")]);
    fails(
        &["train", "--config", &cfg, "--out", s(&out)],
        &["other/config.toml", "train.max_steps"],
    );
    assert!(!out.exists(), "no run folder is left behind");
}

/// `configs/r2r_match_distill.toml` on the real data (skipped without it): the three published
/// R2R agents, of two architectures, load as teachers of the deep agent, and two iterations log
/// a finite `L_KD` beside the expert's `L_IL`.
#[test]
fn the_published_r2r_ensemble_distils_into_one_agent_on_real_data() {
    let Some(data) = data_with_minilm() else {
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/r2r_match_distill.toml");
    let run = dir.path().join("distill");
    train_two_iterations(&cfg, &data, &run);
    let log = log_without_time(&run);
    let iters: Vec<&serde_json::Value> = log.iter().filter(|l| l["loss"].is_object()).collect();
    assert_eq!(iters.len(), 2, "{log:?}");
    for l in iters {
        let (kd, il) = (&l["loss"]["distill"], &l["loss"]["il"]);
        let (kd, il) = (
            kd.as_f64().unwrap_or(f64::NAN),
            il.as_f64().unwrap_or(f64::NAN),
        );
        assert!(kd.is_finite() && kd > 0.0 && il.is_finite(), "{l}");
    }
}
