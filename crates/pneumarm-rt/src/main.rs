//! `pneumarm-rt run` and `pneumarm-rt hil-server` (docs/runtime.md). Bad arguments: one
//! line naming the argument, its value and what is valid, exit code 2.

use pneumarm_rt::clock::install_stop_handlers;
use pneumarm_rt::hal::{Hardware, SimIo};
use pneumarm_rt::rt::{self, Options, Outcome};
use pneumarm_rt::protocol::{command_len, measurement_len};
use pneumarm_rt::serial::{self, SerialIo, DEFAULT_BAUD};
use pneumarm_rt::udp::{self, Lossy, ServerOptions, UdpIo};
use pneumarm_rt::{log, spec};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

const USAGE: &str = "usage: pneumarm-rt run --spec FILE [--io sim|udp://HOST:PORT|serial:///dev/ttyX[?baud=N]] [--out DIR] [--priority N] [--lockstep]\n       \
pneumarm-rt hil-server --spec FILE [--bind HOST:PORT | --serial DEVICE|pty [--baud N]] [--duration S] [--exit-on-stop] [--stats FILE] [--seed N] [--lockstep]\n         \
[--drop P] [--delay P] [--delay-periods N] [--duplicate P] [--corrupt P] [--cut-after S]";

/// Bad input: the line to print, exit 2.
struct Usage(String);

/// The arguments after the subcommand as `--key value` pairs (flags get "").
fn pairs(args: &[String], flags: &[&str], keys: &[&str]) -> Result<BTreeMap<String, String>, Usage> {
    let mut out = BTreeMap::new();
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let key = a.strip_prefix("--").ok_or_else(|| Usage(format!("argument {a:?}: expected an option (--name)")))?;
        if flags.contains(&key) {
            out.insert(key.to_string(), String::new());
        } else if keys.contains(&key) {
            let v = it.next().ok_or_else(|| Usage(format!("--{key}: needs a value")))?;
            out.insert(key.to_string(), v.clone());
        } else {
            let valid: Vec<String> = keys.iter().chain(flags).map(|k| format!("--{k}")).collect();
            return Err(Usage(format!("unknown option --{key}: expected one of {}", valid.join(", "))));
        }
    }
    Ok(out)
}

fn number(m: &BTreeMap<String, String>, key: &str, default: f64, lo: f64, hi: f64) -> Result<f64, Usage> {
    let Some(v) = m.get(key) else { return Ok(default) };
    match v.parse::<f64>() {
        Ok(x) if x >= lo && x <= hi => Ok(x),
        _ => Err(Usage(format!("--{key} {v}: expected a number in [{lo}, {hi}]"))),
    }
}

fn load_spec(m: &BTreeMap<String, String>) -> Result<spec::Arm, Usage> {
    let path = m.get("spec").ok_or_else(|| Usage("--spec FILE is required (written by `pneumarm run` / `pneumarm hil-server`)".into()))?;
    spec::load(path).map_err(|e| Usage(e.0))
}

/// `sim`, `udp://HOST:PORT` or `serial://PATH[?baud=N]`.
enum Io {
    Sim,
    Udp(String),
    Serial(String, u32),
}

/// A baud rate in `text`, one of the standard ones; `what` names the argument.
fn parse_baud(what: &str, text: &str) -> Result<u32, Usage> {
    let bad = || Usage(format!("{what}: baud {text}: expected one of {}", serial::valid_bauds()));
    let baud = text.parse::<u32>().map_err(|_| bad())?;
    serial::baud_code(baud).map_err(|_| bad())?;
    Ok(baud)
}

/// Whether a line at `baud` carries the arm's longer message (framed, 10 bits a byte with
/// start and stop bits) within one period; the line to print if not.
fn check_line_budget(what: &str, baud: u32, joints: usize, period: f64) -> Result<(), Usage> {
    let bytes = measurement_len(joints).max(command_len(joints));
    let frame = bytes + bytes.div_ceil(254) + 1;
    let need = (10 * frame) as f64 / period;
    if f64::from(baud) < need {
        return Err(Usage(format!(
            "{what}: baud {baud}: a {joints}-joint arm's {frame}-byte frames every {:.3} ms need at least {need:.0} baud",
            period * 1e3
        )));
    }
    Ok(())
}

fn parse_io(s: &str) -> Result<Io, Usage> {
    if s == "sim" {
        return Ok(Io::Sim);
    }
    if let Some(addr) = s.strip_prefix("udp://") {
        let ok = addr.rsplit_once(':').is_some_and(|(h, p)| !h.is_empty() && p.parse::<u16>().is_ok_and(|p| p > 0));
        if ok {
            return Ok(Io::Udp(addr.to_string()));
        }
        return Err(Usage(format!("--io {s}: expected udp://HOST:PORT with a port in [1, 65535]")));
    }
    if let Some(rest) = s.strip_prefix("serial://") {
        let (path, query) = rest.split_once('?').unwrap_or((rest, ""));
        if !path.starts_with('/') {
            return Err(Usage(format!("--io {s}: expected serial:///dev/ttyX[?baud=N] with an absolute device path")));
        }
        let baud = match query {
            "" => DEFAULT_BAUD,
            q => match q.strip_prefix("baud=") {
                Some(b) => parse_baud(&format!("--io {s}"), b)?,
                None => return Err(Usage(format!("--io {s}: unknown option {q:?}; expected ?baud=N"))),
            },
        };
        return Ok(Io::Serial(path.to_string(), baud));
    }
    Err(Usage(format!("--io {s}: unknown I/O; expected sim, udp://HOST:PORT or serial:///dev/ttyX[?baud=N]")))
}

fn run(args: &[String]) -> Result<ExitCode, Usage> {
    let m = pairs(args, &["lockstep"], &["spec", "io", "out", "priority"])?;
    let arm = load_spec(&m)?;
    let io = parse_io(m.get("io").map_or("sim", String::as_str))?;
    let priority = number(&m, "priority", 0.0, 0.0, 99.0)? as i32;
    let out = PathBuf::from(m.get("out").map_or("out/run", String::as_str));
    if out.exists() && !out.is_dir() {
        return Err(Usage(format!("--out {}: is a file, expected a folder", out.display())));
    }
    std::fs::create_dir_all(&out).map_err(|e| Usage(format!("--out {}: {e}", out.display())))?;
    let lockstep = m.contains_key("lockstep");
    if lockstep && matches!(io, Io::Sim) {
        return Err(Usage("--lockstep: for an I/O server in lockstep (--io udp:// or serial://); --io sim is in step already".into()));
    }
    let wait_ns = pneumarm_rt::link::lockstep_wait_ns(arm.runtime.watchdog);
    install_stop_handlers();
    let (mut hw, name): (Box<dyn Hardware>, String) = match &io {
        Io::Sim => (Box::new(SimIo::new(arm.plant, &arm.initial_angles, arm.seed)), "sim".into()),
        Io::Udp(a) => {
            let udp = UdpIo::new(a, arm.n).map_err(|e| Usage(e.0))?;
            (Box::new(if lockstep { udp.in_lockstep(wait_ns) } else { udp }), format!("udp://{a}"))
        }
        Io::Serial(path, baud) => {
            check_line_budget(&format!("--io serial://{path}"), *baud, arm.n, arm.period)?;
            let line = SerialIo::open(path, *baud, arm.n).map_err(|e| Usage(e.0))?;
            (Box::new(if lockstep { line.in_lockstep(wait_ns) } else { line }), format!("serial://{path}?baud={baud}"))
        }
    };
    let mut meta = BTreeMap::new();
    meta.insert("names".to_string(), arm.names.join(","));
    meta.insert("period".to_string(), arm.period.to_string());
    meta.insert("io".to_string(), name.clone());
    meta.insert("lockstep".to_string(), lockstep.to_string());
    meta.insert("controllers".to_string(), arm.controllers[..arm.n].iter().map(|c| c.name()).collect::<Vec<_>>().join(","));
    let logger = match log::Logger::start(&out.join("log.mcap"), arm.n, meta) {
        Ok(l) => l,
        Err(e) => return Err(Usage(e)),
    };
    let opts = Options { io: name, priority, ..Options::default() };
    let result = rt::run(&arm, hw.as_mut(), &opts, Some(logger.sender.clone()));
    let logged = logger.finish();
    let summary = match result {
        Ok(s) => s,
        Err(e) => {
            eprintln!("pneumarm-rt: {e}");
            return Ok(ExitCode::from(1));
        }
    };
    if let Err(e) = &logged {
        eprintln!("pneumarm-rt: log: {e}");
    }
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    let tmp = out.join("timing.json.tmp");
    std::fs::write(&tmp, json).and_then(|_| std::fs::rename(&tmp, out.join("timing.json"))).map_err(|e| Usage(format!("--out {}: {e}", out.display())))?;
    let t = &summary.timing;
    let how = match &summary.outcome {
        Outcome::Completed => "completed".to_string(),
        Outcome::SafeStop(r) => format!("safe stop: {r}"),
    };
    println!(
        "{how}; {} cycles, period error median {:.1} us, worst {:.1} us, {} overruns; log {}",
        t.cycles,
        t.period_error_ns.median as f64 / 1e3,
        t.period_error_ns.max as f64 / 1e3,
        t.overruns,
        out.join("log.mcap").display()
    );
    Ok(ExitCode::SUCCESS)
}

fn hil_server(args: &[String]) -> Result<ExitCode, Usage> {
    let m = pairs(
        args,
        &["exit-on-stop", "lockstep"],
        &["spec", "bind", "serial", "baud", "duration", "stats", "seed", "drop", "delay", "delay-periods", "duplicate", "corrupt", "cut-after"],
    )?;
    let arm = load_spec(&m)?;
    let p = |k: &str| number(&m, k, 0.0, 0.0, 1.0);
    let lossy = Lossy {
        drop: p("drop")?,
        delay: p("delay")?,
        duplicate: p("duplicate")?,
        corrupt: p("corrupt")?,
        delay_periods: number(&m, "delay-periods", 3.0, 1.0, 1000.0)? as u32,
        cut_after: number(&m, "cut-after", 0.0, 0.0, 1e6)?,
    };
    let opts = ServerOptions {
        bind: m.get("bind").cloned().unwrap_or_else(|| "127.0.0.1:47800".into()),
        period: arm.period,
        watchdog: arm.runtime.watchdog,
        ramp_time: arm.runtime.stop_ramp_time,
        lossy,
        seed: number(&m, "seed", 0.0, 0.0, 9.0e15)? as u64,
        duration: number(&m, "duration", 0.0, 0.0, 1e7)?,
        exit_on_stop: m.contains_key("exit-on-stop"),
        lockstep: m.contains_key("lockstep"),
    };
    if opts.bind.parse::<std::net::SocketAddr>().is_err() {
        return Err(Usage(format!("--bind {}: expected IP:PORT, e.g. 127.0.0.1:47800", opts.bind)));
    }
    if opts.lockstep && !opts.lossy.is_lossless() {
        return Err(Usage(pneumarm_rt::link::LOCKSTEP_LOSSY.into()));
    }
    if m.contains_key("serial") && m.contains_key("bind") {
        return Err(Usage("--serial and --bind: give one (a serial line or a UDP address)".into()));
    }
    let baud = m.get("baud").map_or(Ok(DEFAULT_BAUD), |b| parse_baud("--baud", b))?;
    if let Some(dev) = m.get("serial") {
        if dev != "pty" && !dev.starts_with('/') {
            return Err(Usage(format!("--serial {dev}: expected a device path (/dev/ttyX) or pty")));
        }
        check_line_budget(&format!("--serial {dev}"), baud, arm.n, arm.period)?;
    }
    install_stop_handlers();
    let io = SimIo::new(arm.plant, &arm.initial_angles, arm.seed);
    let stats = match m.get("serial") {
        Some(dev) => serial::serve(io, &opts, dev, baud, |path| {
            println!("listening on serial://{path}");
            let _ = std::io::stdout().flush();
        }),
        None => udp::serve(io, &opts, |addr| {
            println!("listening on {addr}");
            let _ = std::io::stdout().flush();
        }),
    };
    match stats {
        Ok(s) => {
            let json = serde_json::to_string_pretty(&s).expect("stats serialise");
            if let Some(path) = m.get("stats") {
                std::fs::write(path, &json).map_err(|e| Usage(format!("--stats {path}: {e}")))?;
            }
            println!("stopped after {} periods, {} watchdog trips", s.periods, s.watchdog_trips);
            Ok(ExitCode::SUCCESS)
        }
        Err(e) => Err(Usage(e.0)),
    }
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let result = match args.first().map(String::as_str) {
        Some("run") => run(&args[1..]),
        Some("hil-server") => hil_server(&args[1..]),
        Some("--help" | "-h") | None => {
            println!("{USAGE}");
            return ExitCode::SUCCESS;
        }
        Some(other) => Err(Usage(format!("unknown command {other:?}: expected run or hil-server"))),
    };
    match result {
        Ok(code) => code,
        Err(Usage(line)) => {
            eprintln!("pneumarm-rt: {line}");
            ExitCode::from(2)
        }
    }
}
