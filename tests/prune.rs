//! `[prune] method = "mc-refine"`: a coarse Monte Carlo pass refined near class changes gives
//! the unpruned map's classes for less work, and every computed cell is bit-identical to the
//! same cell of the unpruned sweep.

mod common;

use common::*;

/// Fig. 2.7a's plane (sdof, eta = 0.6) above the rotation region: bimodal at moderate pivot
/// damping, monomodal above ξp ≈ 0.05 — one class boundary across a 14 x 9 grid.
///
/// 768 realizations a cell: with 384, a quarter of the bimodal region's cells come out
/// undetermined, scattered, each one refined with its neighbours, so the work saved depends on
/// the sample; with 768, 16 of 126 are undetermined and 76 cells are computed.
fn spec(name: &str, prune: &str) -> String {
    let d = "linear = { start = 0.02, stop = 0.06, num = 9 }";
    sdof_plane_spec(name, 3, 14, d, (768, 500.0, 200.0), prune)
}

#[test]
fn pruned_map_matches_the_full_map_for_less_work_with_identical_cells() {
    let dir = temp_dir("prune");
    write(&dir, "full.toml", &spec("full", ""));
    write(&dir, "pruned.toml", &spec("pruned", "[prune]\nmethod = \"mc-refine\"\nstride = 4\nband = 1"));
    run_ok(&dir, &["run", "full.toml"]);
    let out = run_ok(&dir, &["run", "pruned.toml"]);
    let log = stderr(&out);
    assert!(log.contains("coarse stage") && log.contains("refine stage"), "{log}");
    let full = read(&dir.join("results/full/points.parquet"));
    let pruned = read(&dir.join("results/pruned/points.parquet"));
    assert_eq!(pruned.num_rows(), full.num_rows(), "one row per cell");
    let source = texts(&pruned, "class_source");
    let computed = source.iter().filter(|s| *s == "monte-carlo").count();
    eprintln!("pruning computed {computed} of {} cells", full.num_rows());
    assert!(computed < full.num_rows() * 7 / 10, "pruning computed {computed} of {} cells", full.num_rows());
    let (cf, cp) = (texts(&full, "pdf_class"), texts(&pruned, "pdf_class"));
    assert!(cf.iter().any(|c| c == "bimodal") && cf.iter().any(|c| c != "bimodal"), "the map has a boundary: {cf:?}");
    // The stated loss: no cell whose class both maps determine differs; a filled cell may
    // take a neighbour's class where the unpruned map's own ensemble was undetermined
    // (768 realizations still leave a few such cells inside the bimodal region).
    let determined = |c: &str| c != "undetermined";
    let differ: Vec<usize> = (0..cf.len()).filter(|&i| cf[i] != cp[i]).collect();
    let contradict: Vec<usize> = differ.iter().copied().filter(|&i| determined(&cf[i]) && determined(&cp[i])).collect();
    eprintln!(
        "classes differ from the unpruned map in {} of {} cells, {} of them with both classes determined",
        differ.len(),
        cf.len(),
        contradict.len()
    );
    assert!(contradict.is_empty(), "determined classes differ at {contradict:?}: {cf:?} vs {cp:?}");
    assert!(differ.len() <= cf.len() / 10, "classes differ at {differ:?}");
    assert!(differ.iter().all(|&i| source[i] == "filled"));
    let (pf, pp) = (floats(&full, "theta_dot_ms"), floats(&pruned, "theta_dot_ms"));
    for i in 0..pf.len() {
        if source[i] == "monte-carlo" {
            assert_eq!(pf[i].to_bits(), pp[i].to_bits(), "cell {i} differs from the unpruned sweep");
        } else {
            assert!(pp[i].is_nan(), "a filled cell carries no Monte Carlo number");
        }
    }
    let map = read(&dir.join("results/pruned/bifurcation_map.parquet"));
    assert_eq!(texts(&map, "class_source"), source);
    assert!(dir.join("results/pruned/plots/bifurcation_map.png").exists());
    let status = run_ok(&dir, &["status", "results/pruned"]);
    let text = String::from_utf8_lossy(&status.stdout).into_owned();
    assert!(text.contains("stage coarse") && text.contains("stage refine"), "{text}");
    // A rerun finds everything done and merges the same values.
    run_ok(&dir, &["run", "pruned.toml"]);
    assert_same_values(&pruned, &read(&dir.join("results/pruned/points.parquet")));
    screened_map_fills_only_confident_cells(&dir, &full);
}

/// `[prune] method = "screen"` on three D columns of the same map (their values exactly the
/// full map's, so every cell has the full map's key): the averaged detector fills only cells it
/// is confident about, away from predicted changes and outside the audit; Monte Carlo cells
/// are bit-identical to the full map's; where the full map is determined, no filled cell
/// contradicts it.
fn screened_map_fills_only_confident_cells(dir: &std::path::Path, full: &ipva::arrow::record_batch::RecordBatch) {
    let d = floats(full, "D");
    let mut columns: Vec<f64> = Vec::new();
    for x in d {
        if !columns.iter().any(|c| c.to_bits() == x.to_bits()) {
            columns.push(x);
        }
    }
    let picked = format!("[{:?}, {:?}, {:?}]", columns[0], columns[4], columns[8]);
    let text = spec("screened", "[prune]\nmethod = \"screen\"\naudit = 0.2")
        .replace("linear = { start = 0.02, stop = 0.06, num = 9 }", &format!("values = {picked}"));
    assert!(text.contains(&picked));
    write(dir, "screened.toml", &text);
    let plan = run_ok(dir, &["plan", "screened.toml"]);
    assert!(
        String::from_utf8_lossy(&plan.stdout).contains("pruned (screen, audit 0.2"),
        "plan says what the screen sends to Monte Carlo"
    );
    let log = stderr(&run_ok(dir, &["run", "screened.toml"]));
    assert!(log.contains("screen stage") && log.contains("monte-carlo stage") && log.contains("screen audit"), "{log}");
    let s = read(&dir.join("results/screened/points.parquet"));
    assert_eq!(s.num_rows(), 14 * 3);
    let full_keys = texts(full, "key");
    let row_in_full: Vec<usize> =
        texts(&s, "key").iter().map(|k| full_keys.iter().position(|f| f == k).expect("a full-map cell")).collect();
    let (source, class, predicted) = (texts(&s, "class_source"), texts(&s, "pdf_class"), texts(&s, "averaged_class"));
    let reason = s.column_by_name("screen_reason").expect("screen_reason");
    let confident = s.column_by_name("averaged_confident").expect("averaged_confident");
    let confident = confident.as_any().downcast_ref::<ipva::arrow::array::BooleanArray>().expect("bool");
    let (theta, full_theta, full_class) =
        (floats(&s, "theta_dot_ms"), floats(full, "theta_dot_ms"), texts(full, "pdf_class"));
    let (mut filled, mut computed, mut checked) = (0, 0, 0);
    for i in 0..s.num_rows() {
        let j = row_in_full[i];
        if source[i] == "averaged" {
            filled += 1;
            assert!(confident.value(i) && reason.is_null(i), "cell {i}: filled only where confident and not chosen");
            assert_eq!(class[i], predicted[i]);
            assert!(theta[i].is_nan(), "a filled cell carries no Monte Carlo number");
            if full_class[j] != "undetermined" && class[i] != "undetermined" {
                checked += 1;
                assert_eq!(class[i], full_class[j], "cell {i}: the detector's confident class contradicts Monte Carlo");
            }
        } else {
            computed += 1;
            assert_eq!(source[i], "monte-carlo");
            assert!(!reason.is_null(i));
            assert_eq!(theta[i].to_bits(), full_theta[j].to_bits(), "cell {i} differs from the full map's");
            assert_eq!(class[i], full_class[j]);
        }
        if !confident.value(i) {
            assert_eq!(source[i], "monte-carlo", "cell {i}: not confident, so Monte Carlo");
        }
    }
    eprintln!(
        "screen: {computed} cells by Monte Carlo, {filled} filled, {checked} of them checked against the full map"
    );
    assert!(filled > 0 && computed > 0, "{filled} filled, {computed} computed");
    run_ok(dir, &["report", "results/screened"]);
    let summary = std::fs::read_to_string(dir.join("results/screened/summary.md")).unwrap_or_default();
    assert!(summary.contains("pruned (screen)") && summary.contains("screen audit"), "{summary}");
    let status = String::from_utf8_lossy(&run_ok(dir, &["status", "results/screened"]).stdout).into_owned();
    assert!(status.contains("stage screen") && status.contains("stage monte-carlo"), "{status}");
}

#[test]
fn pruning_refuses_wpi_and_shards() {
    let dir = temp_dir("prune_bad");
    write(&dir, "wpi.toml", &spec("w", "[prune]\nmethod = \"wpi\""));
    let out = run(&dir, &["run", "wpi.toml"]);
    assert!(!out.status.success());
    let err = stderr(&out);
    assert!(err.contains("wpi.toml:") && err.contains("prune.method") && err.contains("mc-refine"), "{err}");
    write(&dir, "p.toml", &spec("p", "[prune]\nmethod = \"mc-refine\""));
    // The shards of a pruned sweep are those of a stage, and a later stage waits for the first.
    let out = run(&dir, &["run", "p.toml", "--shard", "0/3"]);
    assert!(!out.status.success());
    assert!(stderr(&out).contains("--stage coarse") && stderr(&out).contains("ipva run p.toml"), "{}", stderr(&out));
    let out = run(&dir, &["run", "p.toml", "--stage", "refine", "--shard", "0/3"]);
    assert!(!out.status.success() && stderr(&out).contains("not done yet"), "{}", stderr(&out));
    let out = run(&dir, &["run", "p.toml", "--stage", "fine", "--shard", "0/3"]);
    assert!(!out.status.success() && stderr(&out).contains("coarse, refine"), "{}", stderr(&out));
    // Stage by stage with --threads, as SLURM tasks run them: choosing the second stage reads
    // the first on the worker threads, so --threads must be applied before that read.
    for i in 0..3 {
        run_ok(&dir, &["run", "p.toml", "--stage", "coarse", "--shard", &format!("{i}/3"), "--threads", "1"]);
    }
    let refine: Vec<_> = (1..=3)
        .map(|n| run(&dir, &["run", "p.toml", "--stage", "refine", "--shard", &format!("0/{n}"), "--threads", "1"]))
        .collect();
    assert!(refine.iter().all(|o| !stderr(o).contains("thread pool")), "{}", stderr(&refine[0]));
    assert!(refine.iter().any(|o| o.status.success()), "{}", stderr(&refine[2]));
    // Bad screen keys: each refused with its line and the allowed range; nothing is run.
    for (extra, key, line, allowed) in [
        ("method = \"screen\"\naudit = 1.5", "prune.audit", 21, "allowed: 0 to 1"),
        ("method = \"screen\"\nstride = 4", "prune.stride", 21, "remove it"),
        ("method = \"mc-refine\"\naudit = 0.1", "prune.audit", 21, "remove it"),
        ("method = \"screen\"\nband = 40", "prune.band", 21, "allowed: 0 to 16"),
    ] {
        write(&dir, "s.toml", &spec("s", &format!("[prune]\n{extra}")));
        let out = run(&dir, &["run", "s.toml"]);
        let err = stderr(&out);
        assert!(!out.status.success(), "{extra}");
        assert!(
            err.contains(&format!("s.toml:{line}:")) && err.contains(key) && err.contains(allowed),
            "{extra}: {err}"
        );
        assert!(!dir.join("results/s").exists());
    }
    let averaged = spec("a", "[method]\nkind = \"averaged\"\n[prune]\nmethod = \"screen\"");
    write(&dir, "a.toml", &averaged);
    let out = run(&dir, &["run", "a.toml"]);
    assert!(!out.status.success() && stderr(&out).contains("runs no Monte Carlo"), "{}", stderr(&out));
}

/// The staged driver with three stages (the test strategy `test-three-stages`): each stage is
/// chosen from the rows before it, the third revisits a cell with twice the realizations, and
/// every computed cell is the unstaged sweep's, bit for bit, the revisited one that of an
/// unstaged sweep at twice the realizations (its streams are a function of (seed, key,
/// realization index) only). Stage by stage as SLURM tasks run them gives the same table.
#[test]
fn three_stage_strategy_equals_the_unstaged_sweep_bit_for_bit() {
    let dir = temp_dir("prune_three");
    write(&dir, "three.toml", &three_stage_spec("three", true, 48));
    write(&dir, "plain.toml", &three_stage_spec("plain", false, 48));
    write(&dir, "doubled.toml", &three_stage_spec("doubled", false, 96));
    let out = run_ok(&dir, &["run", "three.toml"]);
    let log = stderr(&out);
    assert!(log.contains("one stage") && log.contains("two stage") && log.contains("three stage"), "{log}");
    run_ok(&dir, &["run", "plain.toml"]);
    run_ok(&dir, &["run", "doubled.toml"]);
    let staged = read(&dir.join("results/three/points.parquet"));
    let plain = read(&dir.join("results/plain/points.parquet"));
    let doubled = read(&dir.join("results/doubled/points.parquet"));
    let (revisited, computed) = assert_three_stages_equal_unstaged(&staged, &plain, &doubled);
    eprintln!("three stages: {computed} of 9 cells computed, cell {revisited} revisited with twice the realizations");
    for stage in ["one", "two", "three"] {
        assert!(dir.join("results/three/shards").join(stage).is_dir(), "stage {stage} has its shard directory");
    }
    let status = String::from_utf8_lossy(&run_ok(&dir, &["status", "results/three"]).stdout).into_owned();
    assert!(["stage one", "stage two", "stage three", "merged:"].iter().all(|s| status.contains(s)), "{status}");

    // Stage by stage, shard by shard, as SLURM's tasks do: a stage waits for the one before it.
    let out = run(&dir, &["run", "three.toml", "--out", "bystage", "--stage", "two", "--shard", "0/2"]);
    assert!(!out.status.success() && stderr(&out).contains("not done yet"), "{}", stderr(&out));
    for stage in ["one", "two", "three"] {
        // `stage two: 3 points, 0 of 2 shards done`: a stage has as many shards as the sweep, or
        // one a point where it has fewer points.
        // The first stage's are the sweep's two (the directory does not exist yet).
        let status = String::from_utf8_lossy(&run(&dir, &["status", "bystage"]).stdout).into_owned();
        let line = status.lines().find(|l| l.starts_with(&format!("stage {stage}: ")));
        let n: usize =
            line.map_or(2, |l| l.rsplit(" of ").next().unwrap().split_whitespace().next().unwrap().parse().unwrap());
        for i in 0..n {
            let shard = format!("{i}/{n}");
            run_ok(&dir, &["run", "three.toml", "--out", "bystage", "--stage", stage, "--shard", &shard]);
        }
    }
    run_ok(&dir, &["merge", "bystage"]);
    assert_same_values(&staged, &read(&dir.join("bystage/points.parquet")));
}

/// The commands ipva suggests for a staged sweep are ones it accepts: a merge refused for a
/// missing shard names `--stage` with the shard, and running that command finishes it; a
/// later stage run from an edited spec is refused as a different sweep, not as a stage that
/// is not done.
#[test]
fn advice_on_a_staged_sweep_is_advice_ipva_accepts() {
    let dir = temp_dir("prune_advice");
    write(&dir, "a.toml", &three_stage_spec("a", true, 48));
    run_ok(&dir, &["run", "a.toml", "--stage", "one", "--shard", "0/2"]);
    let out = run(&dir, &["merge", "results/a"]);
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    let advice = err.lines().map(str::trim).find(|l| l.starts_with("ipva run ")).unwrap_or_else(|| panic!("{err}"));
    assert!(advice.contains("--stage one --shard 1/2"), "{err}");
    let words: Vec<&str> = advice.split_whitespace().skip(1).collect();
    run_ok(&dir, &words);
    run_ok(&dir, &["run", "a.toml", "--stage", "two", "--shard", "0/2"]);
    // The same sweep with another seed: a different sweep, said as such.
    write(&dir, "a.toml", &three_stage_spec("a", true, 48).replace("seed = 7", "seed = 8"));
    let out = run(&dir, &["run", "a.toml", "--stage", "two", "--shard", "1/2"]);
    let err = stderr(&out);
    assert!(!out.status.success() && err.contains("different sweep") && !err.contains("not done"), "{err}");
}

/// Two `ipva run` of one staged sweep into one directory at once: the second leaves the shard
/// the first holds to it, does the rest, waits for the first to let go and goes on to the
/// next stages; both succeed, and the merged table is a single run's.
#[test]
fn two_runs_into_one_directory_both_finish_every_stage() {
    let dir = temp_dir("prune_concurrent");
    // About half a second a point on one thread, so that the second run starts while the first
    // holds the first stage's first shard.
    write(&dir, "c.toml", &three_stage_spec("c", true, 960));
    let spawn = || {
        ipva()
            .current_dir(&dir)
            .args(["run", "c.toml", "--threads", "1"])
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap()
    };
    let first = spawn();
    let lock = dir.join("results/c/shards/one").join(ipva::shard::ShardId { index: 0, count: 2 }.lock_file());
    let started = std::time::Instant::now();
    while !lock.exists() {
        assert!(started.elapsed() < std::time::Duration::from_secs(60), "the first run never took its lock");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    let second = spawn();
    let (a, b) = (first.wait_with_output().unwrap(), second.wait_with_output().unwrap());
    assert!(a.status.success(), "the first run: {}", stderr(&a));
    assert!(b.status.success(), "the second run: {}", stderr(&b));
    assert!(stderr(&b).contains("left to the run that holds it"), "{}", stderr(&b));
    assert!(stderr(&b).contains("three stage"), "the second run went on to the last stage: {}", stderr(&b));
    run_ok(&dir, &["run", "c.toml", "--out", "single"]);
    assert_same_values(&read(&dir.join("single/points.parquet")), &read(&dir.join("results/c/points.parquet")));
}
