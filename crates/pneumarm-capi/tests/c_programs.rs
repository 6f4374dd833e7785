//! C programs compiled with the system compiler (`$CC`, else `cc`) against the generated
//! header and the library this test run built, then run: a closed loop through the C API
//! matched against the same loop on the Rust core, the same with the safety supervisor in
//! the loop, the error paths seen from C, and the example of docs/c-api.md.

use pneumarm_core::actuation::joint::{AntagonisticJointParams, JointLoad, JointState, PairHysteresis};
use pneumarm_core::actuation::muscle::MuscleParams;
use pneumarm_core::actuation::valve::ValveParams;
use pneumarm_core::control::adrc::AdrcParams;
use pneumarm_core::control::controller::{Controller, OutputLimits, Reference};
use pneumarm_core::control::joint_controller::JointController;
use pneumarm_core::control::npsmc::NpsmcParams;
use pneumarm_core::control::observer::LesoParams;
use pneumarm_core::control::pid::PidParams;
use pneumarm_core::control::psmc::PsmcParams;
use std::path::{Path, PathBuf};
use std::process::Command;

const CRATE: &str = env!("CARGO_MANIFEST_DIR");

/// Where cargo put `libpneumarm_capi.{a,so}` for this test run: `deps/`, beside this test
/// executable (`cargo test` builds every crate type of the library there and copies them up
/// to the profile directory only on `cargo build`, so those may be stale).
fn lib_dir() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().unwrap().to_path_buf();
    assert!(dir.join("libpneumarm_capi.a").exists(), "no libpneumarm_capi.a in {}", dir.display());
    dir
}

/// How a program links the library.
#[derive(Clone, Copy)]
enum Link {
    /// `libpneumarm_capi.a`, as firmware and most C builds would.
    Static,
    /// `libpneumarm_capi.so`, as FFI loaders do.
    Shared,
}

/// Compiles the C source `source` (a file) to an executable and returns its path. Warnings
/// are errors, FP contraction is off so C does the same roundings as Rust.
fn compile(source: &Path, name: &str, link: Link, defines: &[&str]) -> PathBuf {
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let lib = lib_dir();
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut cmd = Command::new(&cc);
    cmd.args(["-std=c11", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2", "-ffp-contract=off"])
        .arg("-I")
        .arg(Path::new(CRATE).join("include"))
        .args(defines)
        .arg(source)
        .arg("-o")
        .arg(&out);
    match link {
        Link::Static => cmd.arg(lib.join("libpneumarm_capi.a")).args(["-lpthread", "-ldl", "-lm"]),
        Link::Shared => cmd
            .arg("-L")
            .arg(&lib)
            .arg(format!("-Wl,-rpath,{}", lib.display()))
            .args(["-lpneumarm_capi", "-lm"]),
    };
    let result = cmd.output().unwrap_or_else(|e| panic!("cannot run the C compiler {cc}: {e}"));
    assert!(
        result.status.success(),
        "{cc} failed on {}:\n{}",
        source.display(),
        String::from_utf8_lossy(&result.stderr)
    );
    out
}

/// Runs `exe` with `args`; returns stdout, failing with its stderr if it exits non-zero.
fn run(exe: &Path, args: &[&str]) -> String {
    let result = Command::new(exe).args(args).output().unwrap();
    let stdout = String::from_utf8(result.stdout).unwrap();
    assert!(
        result.status.success(),
        "{} {args:?} exited with {}:\n{stdout}\n{}",
        exe.display(),
        result.status,
        String::from_utf8_lossy(&result.stderr)
    );
    stdout
}

fn c_source(name: &str) -> PathBuf {
    Path::new(CRATE).join("tests").join("c").join(name)
}

/// One period of the loop as C prints it: measurement, command, both valve voltages.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Row {
    measurement: f64,
    command: f64,
    voltages: [f64; 2],
}

/// The closed loop of `tests/c/closed_loop.c`, written directly on the Rust core: the same
/// joint, valve, gains, reference and plant arithmetic, none of it through the C API.
fn rust_loop(kind: &str) -> (Vec<Row>, [f64; 6]) {
    const T: f64 = 1e-3;
    const SUBSTEPS: usize = 4;
    const RESOLUTION: f64 = std::f64::consts::TAU / 10000.0; // the literal tests/c/loop.h uses
    let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
    let joint = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3.0e5, 6.0e5, load).unwrap();
    let valve = ValveParams::new(6.0e5, 10.0, 0.03, 0.0).unwrap();
    let (lo, hi) = joint.pressure_difference_range();
    let b = joint.input_gain(0.0);
    let limits = OutputLimits::new(lo, hi).unwrap();
    let leso = LesoParams::new(300.0, 0.8 * b, T).unwrap().with_input_model(0.03, 0.0).unwrap();
    let c = match kind {
        "pid" => JointController::Pid(PidParams::new(400.0 / b, 4000.0 / b, 30.0 / b, 0.002, T, limits).unwrap()),
        "psmc" => JointController::Psmc(PsmcParams::new(400.0 / b, 4000.0 / b, 30.0 / b, 0.05, 1.0e5, T, limits).unwrap()),
        "npsmc" => JointController::Npsmc(NpsmcParams::new(900.0, 60.0, 20.0, 20.0, leso, limits).unwrap()),
        "adrc" => JointController::Adrc(AdrcParams::new(30.0, leso, limits).unwrap()),
        _ => unreachable!(),
    };
    let mut s = c.initial_state(0.0);
    let mut x = JointState::default();
    let mut hysteresis = PairHysteresis::default();
    let (mut pl, mut pr) = (3.0e5, 3.0e5);
    let h = T / SUBSTEPS as f64;
    let lag = h / (0.03 + h);
    let mut rows = Vec::new();
    let mut command = 0.0;
    for k in 0..2000 {
        let t = k as f64 * T;
        let sn = if t < 1.0 { t / 1.0 } else { 1.0 };
        let (s2, s3) = (sn * sn, sn * sn * sn);
        let r = Reference {
            position: 0.3 * (10.0 * s3 - 15.0 * s3 * sn + 6.0 * s3 * s2),
            velocity: if t < 1.0 { 0.3 / 1.0 * (30.0 * s2 - 60.0 * s3 + 30.0 * s3 * sn) } else { 0.0 },
            acceleration: if t < 1.0 { 0.3 / (1.0 * 1.0) * (60.0 * sn - 180.0 * s2 + 120.0 * s3) } else { 0.0 },
        };
        let y = (x.angle / RESOLUTION + 0.5).floor() * RESOLUTION;
        command = c.step(&mut s, &r, y);
        let (sl, sr) = joint.pressures(command);
        let voltages = [valve.voltage_for(sl), valve.voltage_for(sr)];
        let (tl, tr) = (valve.pressure_for(voltages[0]), valve.pressure_for(voltages[1]));
        for _ in 0..SUBSTEPS {
            pl += (tl - pl) * lag;
            pr += (tr - pr) * lag;
            joint.step(&mut x, &mut hysteresis, pl, pr, 0.0, h);
        }
        rows.push(Row { measurement: y, command, voltages });
    }
    let t = c.terms(&s);
    let v = |o: Option<f64>| o.unwrap_or(0.0);
    (rows, [v(t.proxy), v(t.disturbance), v(t.velocity_estimate), v(t.sliding), v(t.coupling), command])
}

fn parse(stdout: &str) -> (Vec<Row>, u32, [f64; 6]) {
    let mut rows = Vec::new();
    let mut terms = None;
    for line in stdout.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f[0] == "terms" {
            let v: Vec<f64> = f[2..].iter().map(|s| s.parse().unwrap()).collect();
            terms = Some((f[1].parse().unwrap(), [v[0], v[1], v[2], v[3], v[4], v[5]]));
        } else {
            assert_eq!(f[0].parse::<usize>().unwrap(), rows.len());
            let v: Vec<f64> = f[1..].iter().map(|s| s.parse().unwrap()).collect();
            rows.push(Row { measurement: v[0], command: v[1], voltages: [v[2], v[3]] });
        }
    }
    let (present, terms) = terms.expect("no terms line");
    (rows, present, terms)
}

/// Largest difference relative to `1 + |rust|` over every printed value.
fn max_gap(c: &[Row], rust: &[Row]) -> f64 {
    let mut gap: f64 = 0.0;
    for (a, b) in c.iter().zip(rust) {
        for (x, y) in [
            (a.measurement, b.measurement),
            (a.command, b.command),
            (a.voltages[0], b.voltages[0]),
            (a.voltages[1], b.voltages[1]),
        ] {
            gap = gap.max((x - y).abs() / (1.0 + y.abs()));
        }
    }
    gap
}

/// For each controller, 2 s of a minimum-jerk move and hold run from C through the shared
/// library give, period by period, the measurement, command and valve voltages the Rust
/// core gives for the same loop (printed with 17 digits, so to the last bit; asserted within
/// 1e-12 relative), and the same final terms. The loop also does what a loop should: it
/// settles within 0.01 rad of the 0.3 rad target and the voltages stay in the valve's
/// 0-10 V, so the comparison is of a working loop and not of two equal failures.
#[test]
fn closed_loop_from_c_matches_the_rust_core() {
    let exe = compile(&c_source("closed_loop.c"), "closed_loop", Link::Shared, &[]);
    let bits = [("pid", 16), ("psmc", 1 | 8 | 16), ("npsmc", 31), ("adrc", 2 | 4)];
    for (kind, present) in bits {
        let (c_rows, c_present, c_terms) = parse(&run(&exe, &[kind]));
        let (rust_rows, rust_terms) = rust_loop(kind);
        assert_eq!(c_rows.len(), 2000, "{kind}");
        let gap = max_gap(&c_rows, &rust_rows);
        assert!(gap <= 1e-12, "{kind}: C and Rust differ by {gap:e}");
        assert_eq!(c_present, present, "{kind}");
        for (a, b) in c_terms.iter().zip(rust_terms) {
            assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "{kind} terms: {c_terms:?} vs {rust_terms:?}");
        }
        let last = c_rows.last().unwrap();
        assert!((last.measurement - 0.3).abs() < 0.01, "{kind} ends at {}", last.measurement);
        assert!(c_rows.iter().all(|r| r.voltages.iter().all(|v| (0.0..=10.0).contains(v))), "{kind}");
        println!("{kind}: max relative gap {gap:e}, final angle {:.5} rad", last.measurement);
    }
}

/// `tests/c/errors.c`, linked statically: null pointers, refused parameters with their exact
/// messages, uninitialised and wrong-kind handles, NaN/inf samples that get the neutral
/// command and leave no trace, terms, reset, copies, the joint and valve models against
/// hand-derived values, and the supervisor's refusals, watchdog and reset. Every check must pass, and there must be as many as the source has.
#[test]
fn error_paths_from_c() {
    let version = format!("-DEXPECTED_VERSION=\"{}\"", env!("CARGO_PKG_VERSION"));
    let source = c_source("errors.c");
    let exe = compile(&source, "errors", Link::Static, &[&version]);
    let out = run(&exe, &[]);
    let failed: Vec<&str> = out.lines().filter(|l| l.starts_with("FAIL")).collect();
    assert!(failed.is_empty(), "{failed:#?}");
    let text = std::fs::read_to_string(&source).unwrap();
    // Every call of `check(` or `expect(` in the source, less their two definitions and
    // `expect`'s own call of `check`.
    let checks = text.matches("check(").count() + text.matches("expect(").count() - 3;
    let passed = out.lines().filter(|l| l.starts_with("ok ")).count();
    assert_eq!(passed, checks, "{out}");
    assert!(out.ends_with(&format!("{passed} passed, 0 failed\n")), "{out}");
}

/// The text of the first fenced block of `language` after `heading` in `markdown`.
fn fenced_block<'a>(markdown: &'a str, heading: &str, language: &str) -> &'a str {
    let after = &markdown[markdown.find(heading).unwrap_or_else(|| panic!("no {heading}"))..];
    let open = format!("```{language}\n");
    let start = after.find(&open).unwrap_or_else(|| panic!("no {language} block after {heading}")) + open.len();
    let len = after[start..].find("```").unwrap();
    &after[start..start + len]
}

/// The minimal example of docs/c-api.md compiles (warnings as errors) against the header,
/// links, runs, and prints exactly the output the page shows after it.
#[test]
fn docs_example_compiles_and_prints_what_the_page_says() {
    let page = std::fs::read_to_string(Path::new(CRATE).join("../../docs/c-api.md")).unwrap();
    let code = fenced_block(&page, "## A minimal example", "c");
    let shown = fenced_block(&page, "## A minimal example", "text");
    let source = Path::new(env!("CARGO_TARGET_TMPDIR")).join("docs_example.c");
    std::fs::write(&source, code).unwrap();
    let exe = compile(&source, "docs_example", Link::Static, &[]);
    assert_eq!(run(&exe, &[]), shown);
}

/// The header is plain C99 and usable from C++ (its `extern "C"` guards): a program that
/// includes it compiles under `-std=c99 -pedantic` and as C++17 (`$CXX`, else `c++`),
/// links, and gets `PA_ERR_NULL_POINTER` for a NULL parameter struct.
#[test]
fn header_is_c99_and_cpp() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"));
    let lib = lib_dir().join("libpneumarm_capi.a");
    let include = Path::new(CRATE).join("include");
    for (compiler, std, file, null) in [
        (std::env::var("CC").unwrap_or_else(|_| "cc".into()), "-std=c99", "hosts.c", "NULL"),
        (std::env::var("CXX").unwrap_or_else(|_| "c++".into()), "-std=c++17", "hosts.cpp", "nullptr"),
    ] {
        let source = dir.join(file);
        std::fs::write(
            &source,
            format!(
                "#include <stddef.h>\n#include \"pneumarm.h\"\nint main(void) {{\n  PaController c;\n  \
                 return pa_pid_init(&c, {null}, 0.0, {null}, 0) == PA_ERR_NULL_POINTER ? 0 : 1;\n}}\n"
            ),
        )
        .unwrap();
        let exe = dir.join(format!("{file}.out"));
        let result = Command::new(&compiler)
            .args([std, "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"])
            .arg(&include)
            .arg(&source)
            .arg(&lib)
            .args(["-lpthread", "-ldl", "-lm", "-o"])
            .arg(&exe)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {compiler}: {e}"));
        assert!(result.status.success(), "{compiler} {std}:\n{}", String::from_utf8_lossy(&result.stderr));
        run(&exe, &[]);
    }
}

/// One period of `tests/c/supervised.c`: mode name, the two pressures sent, the reading.
#[derive(Debug, Clone, PartialEq)]
struct SupervisedRow {
    mode: String,
    pressures: [f64; 2],
    measurement: f64,
}

/// `tests/c/supervised.c` on the Rust core: the same joint, NPSMC, supervisor settings,
/// reference, NaN reading, stop request and plant arithmetic, none of it through the C API.
fn rust_supervised() -> (Vec<SupervisedRow>, String) {
    use pneumarm_core::safety::supervisor::{SafeAction, SafetyConfig, SupervisorParams};
    const T: f64 = 1e-3;
    const RESOLUTION: f64 = std::f64::consts::TAU / 10000.0;
    let load = JointLoad::new(0.05, 2.0, 0.0, 0.3, 0.05).unwrap();
    let joint = AntagonisticJointParams::new(MuscleParams::festo_mas20(0.3).unwrap(), 0.03, 0.125, 3.0e5, 6.0e5, load).unwrap();
    let (lo, hi) = joint.pressure_difference_range();
    let b = joint.input_gain(0.0);
    let leso = LesoParams::new(300.0, 0.8 * b, T).unwrap().with_input_model(0.03, 0.0).unwrap();
    let c = JointController::Npsmc(NpsmcParams::new(900.0, 60.0, 20.0, 20.0, leso, OutputLimits::new(lo, hi).unwrap()).unwrap());
    let mut cs = c.initial_state(0.0);
    let config = SafetyConfig { soft_start_time: 0.5, action: SafeAction::Vent, ..SafetyConfig::default() };
    let sup = SupervisorParams::pma(&config, &joint, joint.angle_limits(), T).unwrap();
    let mut ss = sup.initial_state([0.0, 0.0]);
    let mut x = JointState::default();
    let mut hysteresis = PairHysteresis::default();
    let (mut pl, mut pr) = (0.0, 0.0);
    let h = T / 4.0;
    let lag = h / (0.03 + h);
    let mut rows = Vec::new();
    for k in 0..2600 {
        let t = k as f64 * T;
        let tm = if t < 0.6 { 0.0 } else { t - 0.6 };
        let moving = tm > 0.0 && tm < 1.0;
        let sn = if tm < 1.0 { tm / 1.0 } else { 1.0 };
        let (s2, s3) = (sn * sn, sn * sn * sn);
        let r = Reference {
            position: 0.3 * (10.0 * s3 - 15.0 * s3 * sn + 6.0 * s3 * s2),
            velocity: if moving { 0.3 / 1.0 * (30.0 * s2 - 60.0 * s3 + 30.0 * s3 * sn) } else { 0.0 },
            acceleration: if moving { 0.3 / (1.0 * 1.0) * (60.0 * sn - 180.0 * s2 + 120.0 * s3) } else { 0.0 },
        };
        let mut y = (x.angle / RESOLUTION + 0.5).floor() * RESOLUTION;
        if k == 1000 {
            y = f64::NAN;
        }
        if k == 2000 {
            sup.request_stop(&mut ss);
        }
        sup.step(&mut ss, &c, &mut cs, &r, y, t, false);
        let [cl, cr] = ss.output;
        for _ in 0..4 {
            pl += (cl - pl) * lag;
            pr += (cr - pr) * lag;
            joint.step(&mut x, &mut hysteresis, pl, pr, 0.0, h);
        }
        rows.push(SupervisedRow { mode: ss.mode.name().into(), pressures: ss.output, measurement: y });
    }
    let last = ss.last_transition.unwrap();
    let summary = format!("transitions {} last {} {} -> {} at {:?}", ss.transitions, last.reason.name(), last.from.name(), last.to.name(), last.time);
    (rows, summary)
}

/// A supervised C program's output: per period its index (checked to count from 0), mode and
/// numbers, then the `transitions` summary up to its time (C prints the time with %.17g, Rust
/// with {:?}).
fn supervised_output(out: &str) -> (Vec<(String, Vec<f64>)>, String) {
    let mut rows = Vec::new();
    let mut summary = String::new();
    for line in out.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        if f[0] == "transitions" {
            summary = summary_head(line);
            continue;
        }
        assert_eq!(f[0].parse::<usize>().unwrap(), rows.len());
        rows.push((f[1].to_string(), f[2..].iter().map(|s| s.parse().unwrap()).collect()));
    }
    (rows, summary)
}

/// A `transitions ... at TIME` summary without its time.
fn summary_head(line: &str) -> String {
    line.rsplit_once(" at ").unwrap().0.to_string()
}

/// C against Rust: equal to 1e-12 relative.
fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * (1.0 + b.abs())
}

/// The supervised loop from C, through the shared library, gives period by period the mode,
/// pressures and readings of the same loop on the Rust core (to the last bit, asserted within
/// 1e-12 relative), and behaves as the supervisor is specified, checked against hand-derived
/// values: the soft start raises both pressures together by `P0 / soft_start_time · T`
/// = 600 Pa a period from 0 to P0 in 500 periods while the controller waits, then it runs;
/// the NaN reading at period 1000 holds the previous pressures for that period only (Holding,
/// then Running); the joint has reached the 0.3 rad target by the stop at period 2000; from
/// there the vent lowers the higher muscle by exactly `vent_rate · T` = 100 Pa a period
/// while the lower one stays (the difference leaves first), never raising either.
#[test]
fn supervised_loop_from_c_matches_the_rust_core() {
    let exe = compile(&c_source("supervised.c"), "supervised", Link::Shared, &[]);
    let (printed, summary) = supervised_output(&run(&exe, &[]));
    let rows: Vec<SupervisedRow> = printed
        .into_iter()
        .map(|(mode, v)| SupervisedRow { mode, pressures: [v[0], v[1]], measurement: v[2] })
        .collect();
    let (rust, rust_summary) = rust_supervised();
    assert_eq!(rows.len(), rust.len());
    for (k, (a, b)) in rows.iter().zip(&rust).enumerate() {
        assert_eq!(a.mode, b.mode, "period {k}");
        assert!(close(a.pressures[0], b.pressures[0]) && close(a.pressures[1], b.pressures[1]), "period {k}: {a:?} vs {b:?}");
        assert!(a.measurement.is_nan() && b.measurement.is_nan() || a.measurement == b.measurement, "period {k}");
    }
    assert_eq!(summary, summary_head(&rust_summary));
    assert_eq!(summary, "transitions 4 last commanded running -> safe_stop");

    for (k, row) in rows.iter().enumerate().take(499) {
        let expect = 600.0 * (k + 1) as f64;
        assert_eq!(row.mode, "starting", "period {k}");
        assert!((row.pressures[0] - expect).abs() < 1e-6 && row.pressures[0] == row.pressures[1], "period {k}: {row:?}");
    }
    assert_eq!(rows[499].pressures, [3.0e5, 3.0e5]);
    assert!(rows[500..1000].iter().all(|r| r.mode == "running"));
    assert_eq!((rows[1000].mode.as_str(), rows[1000].pressures), ("holding", rows[999].pressures));
    assert!(rows[1001..2000].iter().all(|r| r.mode == "running"));
    assert!((rows[1999].measurement - 0.3).abs() < 0.01, "{:?}", rows[1999]);
    assert!(rows[2000..].iter().all(|r| r.mode == "safe_stop"));
    for k in 2000..rows.len() {
        let (before, now) = (rows[k - 1].pressures, rows[k].pressures);
        assert!(close(before[0] - now[0], 100.0) && now[1] == before[1], "period {k}: {before:?} -> {now:?}");
    }
}

/// `tests/c/motor_supervised.c` on the Rust core: the same PID, motor supervisor, plant
/// arithmetic, NaN reading and stop; rows of (mode, voltage, reading, angle).
fn rust_motor_supervised() -> (Vec<(String, f64, f64, f64)>, String) {
    use pneumarm_core::safety::supervisor::{ActuatorCommand, SafetyConfig, SupervisorParams};
    const T: f64 = 1e-3;
    const RESOLUTION: f64 = std::f64::consts::TAU / 10000.0;
    let c = JointController::Pid(PidParams::new(200.0, 200.0, 8.0, 2e-3, T, OutputLimits::symmetric(24.0).unwrap()).unwrap());
    let mut cs = c.initial_state(0.0);
    let config = SafetyConfig { voltage_slew_rate: 2.0e4, ..SafetyConfig::default() };
    let sup = SupervisorParams::motor_voltage(&config, 24.0, (-2.0, 2.0), T).unwrap();
    let mut ss = sup.initial_state([0.0, 0.0]);
    let (mut q, mut w, h, nk) = (0.0f64, 0.0f64, T / 4.0, 50.0 * 0.03);
    let mut rows = Vec::new();
    for k in 0..1500 {
        let mut y = (q / RESOLUTION + 0.5).floor() * RESOLUTION;
        if k == 600 {
            y = f64::NAN;
        }
        if k == 1200 {
            sup.request_stop(&mut ss);
        }
        let ActuatorCommand::Voltage(v) = sup.step(&mut ss, &c, &mut cs, &Reference::hold(0.5), y, k as f64 * T, false) else { panic!() };
        for _ in 0..4 {
            let torque = nk * (v - nk * w) / 2.0 - 0.05 * w - 1.0 * q;
            w += h * torque / 0.05;
            q += h * w;
        }
        rows.push((ss.mode.name().to_string(), v, y, q));
    }
    let last = ss.last_transition.unwrap();
    (rows, format!("transitions {} last {} {} -> {} at {:?}", ss.transitions, last.reason.name(), last.from.name(), last.to.name(), last.time))
}

/// A motor joint's loop through `pa_supervisor_init_motor` / `pa_supervisor_step_motor`
/// from C gives period by period the mode, voltage and readings of the same loop on the Rust
/// core (within 1e-12 relative), and behaves as specified, checked by hand: the motor runs
/// from the first period (nothing to ramp); no voltage changes by more than the slew limit,
/// 2e4 V/s · 1 ms = 20 V a period, and none leaves ±24 V; the first command, PID's
/// `kp e + ki T e = 200 · 0.5 + 0.1` = 100.1 V, is saturated to 24 V and arrives as 20 V; the
/// NaN reading at period 600 holds the voltage for that period (Holding, then Running); the
/// joint is within 0.01 rad of its 0.5 rad target before the stop at 1200 (the spring's
/// 0.5 N m is PID's integral's to hold); from the stop the voltage falls to 0 V by at most
/// 20 V a period and stays there. A pair's step on it is refused (the C program checks).
#[test]
fn motor_supervised_loop_from_c_matches_the_rust_core() {
    let exe = compile(&c_source("motor_supervised.c"), "motor_supervised", Link::Static, &[]);
    let (printed, summary) = supervised_output(&run(&exe, &[]));
    let rows: Vec<(String, f64, f64, f64)> = printed.into_iter().map(|(mode, v)| (mode, v[0], v[1], v[2])).collect();
    let (rust, rust_summary) = rust_motor_supervised();
    assert_eq!(rows.len(), rust.len());
    for (k, (a, b)) in rows.iter().zip(&rust).enumerate() {
        assert_eq!(a.0, b.0, "period {k}");
        assert!(close(a.1, b.1) && close(a.3, b.3), "period {k}: {a:?} vs {b:?}");
        assert!(a.2.is_nan() && b.2.is_nan() || a.2 == b.2, "period {k}");
    }
    assert_eq!(summary, summary_head(&rust_summary));
    assert_eq!(summary, "transitions 4 last commanded running -> safe_stop");
    assert_eq!((rows[0].0.as_str(), rows[0].1), ("running", 20.0));
    let mut before = 0.0;
    for (k, r) in rows.iter().enumerate() {
        assert!((r.1 - before).abs() <= 20.0 + 1e-9 && r.1.abs() <= 24.0, "period {k}: {before} -> {}", r.1);
        before = r.1;
    }
    assert_eq!((rows[600].0.as_str(), rows[600].1), ("holding", rows[599].1));
    assert!(rows[1..600].iter().chain(&rows[601..1200]).all(|r| r.0 == "running"));
    assert!((rows[1199].3 - 0.5).abs() < 0.01, "{:?}", rows[1199]);
    assert!(rows[1200..].iter().all(|r| r.0 == "safe_stop"));
    let zero = rows[1200..].iter().position(|r| r.1 == 0.0).expect("the voltage reaches 0 V") + 1200;
    assert!(zero <= 1202 && rows[zero..].iter().all(|r| r.1 == 0.0), "0 V from period {zero}");
}
