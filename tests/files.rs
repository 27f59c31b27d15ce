//! The files a command reads and writes: an output that names an input is
//! refused, symlinks and special files are written through and never
//! replaced, `bgc fmt` keeps what it does not own (mode, links, BOM),
//! temporary files never outlive a command (long names, signals), and only
//! regular files of bounded size are read as models, imports and tables.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

mod common;

use common::{bgc, run_within, tmp, wait_within};

/// A mass on a spring (m = 1, k = 4, x(0) = 0.1), with a table read from
/// `force.csv` and a function from the imported `lib.bg`.
const MODEL: &str = "\
import \"lib.bg\"
param k = 4 [N/m]
param a = 1 [kg]
param b = 1
table F_tab = \"force.csv\"
signal F = table(F_tab, t)
1 v
I mass = a
C spring = 1 / k { init q = 0.1 }
MSe push = half(F) * b
v -> mass
v -> spring
push -> v
output x = q(spring)
sim { t_end = 1, dt_out = 0.1 }
";

const LIB: &str = "fn half(x) = 0.5 * x\n";
const TABLE: &str = "t,F\n0,0\n1,0\n";

/// A fresh folder for one test, holding `m.bg`, `lib.bg` and `force.csv`.
fn case(name: &str) -> PathBuf {
    let dir = tmp(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("m.bg"), MODEL).unwrap();
    std::fs::write(dir.join("lib.bg"), LIB).unwrap();
    std::fs::write(dir.join("force.csv"), TABLE).unwrap();
    dir
}

fn run_in(dir: &Path, args: &[&str]) -> Output {
    bgc().current_dir(dir).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Temporary files a writer left in `dir`.
fn temp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains(".tmp"))
        .collect()
}

/// The refusal of an output that is an input: exit 2, both paths named,
/// the input as it was.
fn assert_refused(o: &Output, out_arg: &str, input: &Path, before: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains(out_arg), "output not named: {err}");
    let name = input.file_name().unwrap().to_string_lossy();
    assert!(err.contains(&*name), "input not named: {err}");
    assert_eq!(std::fs::read_to_string(input).unwrap(), before);
}

#[test]
fn model_runs_as_written() {
    let dir = case("baseline");
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", "x.csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join("x.csv").is_file());
}

#[test]
fn output_that_is_the_table_is_refused() {
    let dir = case("out_table");
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", "force.csv"]);
    assert_refused(&o, "force.csv", &dir.join("force.csv"), TABLE);
    // the same through `..`
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", "sub/../force.csv"]);
    assert_refused(&o, "sub/../force.csv", &dir.join("force.csv"), TABLE);
    let o = run_in(
        &dir,
        &["sweep", "m.bg", "-q", "--set", "k=1,2", "-o", "force.csv"],
    );
    assert_refused(&o, "force.csv", &dir.join("force.csv"), TABLE);
}

#[test]
fn compile_and_dot_refuse_to_overwrite_the_model_or_an_import() {
    let dir = case("out_model");
    let o = run_in(&dir, &["compile", "m.bg", "-o", "m.bg"]);
    assert_refused(&o, "m.bg", &dir.join("m.bg"), MODEL);
    let o = run_in(&dir, &["dot", "m.bg", "-o", "./lib.bg"]);
    assert_refused(&o, "./lib.bg", &dir.join("lib.bg"), LIB);
}

#[cfg(unix)]
#[test]
fn output_through_a_link_to_an_input_is_refused() {
    let dir = case("out_links");
    std::os::unix::fs::symlink("m.bg", dir.join("sym.csv")).unwrap();
    std::fs::hard_link(dir.join("m.bg"), dir.join("hard.csv")).unwrap();
    std::os::unix::fs::symlink("lib.bg", dir.join("sym.svg")).unwrap();
    for out in ["sym.csv", "hard.csv"] {
        let o = run_in(&dir, &["run", "m.bg", "-q", "-o", out]);
        assert_refused(&o, out, &dir.join("m.bg"), MODEL);
    }
    let o = run_in(&dir, &["run", "m.bg", "-q", "--plot", "sym.svg"]);
    assert_refused(&o, "sym.svg", &dir.join("lib.bg"), LIB);
    // a trajectory file of the sweep that is the table
    std::fs::create_dir_all(dir.join("traj")).unwrap();
    std::fs::hard_link(dir.join("force.csv"), dir.join("traj/run_0002.csv")).unwrap();
    let o = run_in(
        &dir,
        &[
            "sweep",
            "m.bg",
            "-q",
            "--set",
            "k=1,2",
            "--traj-dir",
            "traj",
        ],
    );
    assert_refused(&o, "run_0002.csv", &dir.join("force.csv"), TABLE);
    // `bgc plot`: its CSV inputs
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", "res.csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let res = std::fs::read_to_string(dir.join("res.csv")).unwrap();
    std::os::unix::fs::symlink("res.csv", dir.join("res.svg")).unwrap();
    let o = run_in(&dir, &["plot", "res.csv", "-o", "res.svg"]);
    assert_refused(&o, "res.svg", &dir.join("res.csv"), &res);
}

#[cfg(unix)]
#[test]
fn output_to_a_symlink_writes_its_target_and_keeps_the_link() {
    let dir = case("out_symlink");
    std::fs::create_dir_all(dir.join("real")).unwrap();
    std::fs::write(dir.join("real/x.csv"), "old\n").unwrap();
    std::os::unix::fs::symlink("real/x.csv", dir.join("x.csv")).unwrap();
    // a dangling link: its target is created
    std::os::unix::fs::symlink("real/new.rs", dir.join("new.rs")).unwrap();
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", "x.csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let link = std::fs::symlink_metadata(dir.join("x.csv")).unwrap();
    assert!(link.file_type().is_symlink());
    let text = std::fs::read_to_string(dir.join("real/x.csv")).unwrap();
    assert!(text.starts_with("t,x\n"), "{text}");
    assert_eq!(text.lines().count(), 12);
    let o = run_in(&dir, &["compile", "m.bg", "-o", "new.rs"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(dir.join("new.rs"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::read_to_string(dir.join("real/new.rs"))
        .unwrap()
        .contains("fn "));
    assert!(temp_files(&dir).is_empty() && temp_files(&dir.join("real")).is_empty());
}

#[cfg(unix)]
#[test]
fn special_outputs_are_written_not_replaced() {
    use std::os::unix::fs::FileTypeExt;
    let dir = case("out_special");
    std::os::unix::fs::symlink("/dev/null", dir.join("null.csv")).unwrap();
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", "null.csv"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(dir.join("null.csv"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert!(std::fs::metadata("/dev/null")
        .unwrap()
        .file_type()
        .is_char_device());
    // /dev/stdout, a link the kernel resolves to the pipe
    let o = run_in(&dir, &["compile", "m.bg", "-o", "/dev/stdout"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("@generated"));
    // a FIFO: its reader gets the text
    let fifo = dir.join("pipe.dot");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let reader = Command::new("cat")
        .arg(&fifo)
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut cmd = bgc();
    cmd.current_dir(&dir)
        .args(["dot", "m.bg", "-o", "pipe.dot"]);
    let o = run_within(cmd, 5.0).expect("bgc dot -o FIFO hangs");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let got = wait_within(reader, 2.0).expect("the FIFO was not written");
    assert!(String::from_utf8_lossy(&got.stdout).contains("digraph"));
    assert!(std::fs::symlink_metadata(&fifo)
        .unwrap()
        .file_type()
        .is_fifo());
    // a folder is not replaced either
    std::fs::create_dir_all(dir.join("d.rs")).unwrap();
    let o = run_in(&dir, &["compile", "m.bg", "-o", "d.rs"]);
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(stderr(&o).contains("d.rs"));
    assert!(dir.join("d.rs").is_dir());
}

/// Text `bgc fmt` changes (two spaces before `=`), and the same formatted.
const UNFORMATTED: &str =
    "param k  = 4 [N/m]\n1 v\nI mass = 1\nC spring = 1 / k\nv -> mass\nv -> spring\n";

fn formatted() -> String {
    let dir = case("fmt_reference");
    std::fs::write(dir.join("f.bg"), UNFORMATTED).unwrap();
    let o = run_in(&dir, &["fmt", "f.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.join("f.bg")).unwrap();
    assert_ne!(text, UNFORMATTED);
    text
}

#[cfg(unix)]
#[test]
fn fmt_keeps_mode_links_and_untouched_files() {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    let want = formatted();
    let dir = case("fmt_keep");
    // mode
    let f = dir.join("mode.bg");
    std::fs::write(&f, UNFORMATTED).unwrap();
    std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o640)).unwrap();
    let o = run_in(&dir, &["fmt", "mode.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(&f).unwrap(), want);
    assert_eq!(std::fs::metadata(&f).unwrap().mode() & 0o7777, 0o640);
    // a symlink: its target formatted, the link kept
    std::fs::write(dir.join("target.bg"), UNFORMATTED).unwrap();
    std::os::unix::fs::symlink("target.bg", dir.join("link.bg")).unwrap();
    let o = run_in(&dir, &["fmt", "link.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(std::fs::symlink_metadata(dir.join("link.bg"))
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(
        std::fs::read_to_string(dir.join("target.bg")).unwrap(),
        want
    );
    // hard links: both names see the formatted text, still one file
    std::fs::write(dir.join("a.bg"), UNFORMATTED).unwrap();
    std::fs::hard_link(dir.join("a.bg"), dir.join("b.bg")).unwrap();
    let o = run_in(&dir, &["fmt", "a.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::read_to_string(dir.join("b.bg")).unwrap(), want);
    let (a, b) = (
        std::fs::metadata(dir.join("a.bg")).unwrap(),
        std::fs::metadata(dir.join("b.bg")).unwrap(),
    );
    assert_eq!((a.ino(), a.nlink()), (b.ino(), 2));
    // an already formatted file is not touched
    let done = dir.join("done.bg");
    std::fs::write(&done, &want).unwrap();
    let old = std::time::SystemTime::UNIX_EPOCH + Duration::from_secs(1_000_000_000);
    std::fs::File::options()
        .write(true)
        .open(&done)
        .unwrap()
        .set_modified(old)
        .unwrap();
    let o = run_in(&dir, &["fmt", "done.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(std::fs::metadata(&done).unwrap().modified().unwrap(), old);
    assert!(temp_files(&dir).is_empty());
}

#[test]
fn fmt_leaves_a_byte_order_mark() {
    let want = formatted();
    let dir = case("fmt_bom");
    let f = dir.join("bom.bg");
    std::fs::write(&f, format!("\u{feff}{UNFORMATTED}")).unwrap();
    let o = run_in(&dir, &["fmt", "bom.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert_eq!(
        std::fs::read_to_string(&f).unwrap(),
        format!("\u{feff}{want}")
    );
    let o = run_in(&dir, &["fmt", "--check", "bom.bg"]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

#[cfg(unix)]
#[test]
fn fmt_refuses_a_fifo() {
    let dir = case("fmt_fifo");
    assert!(Command::new("mkfifo")
        .arg(dir.join("p.bg"))
        .status()
        .unwrap()
        .success());
    let mut cmd = bgc();
    cmd.current_dir(&dir).args(["fmt", "p.bg"]);
    let o = run_within(cmd, 5.0).expect("bgc fmt FIFO hangs");
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("p.bg") && stderr(&o).contains("not a regular file"));
}

#[test]
fn temporary_names_fit_the_name_limit() {
    let dir = case("long_name");
    // 255 bytes, the usual limit of a file name
    let name = format!("{}.csv", "x".repeat(251));
    let o = run_in(&dir, &["run", "m.bg", "-q", "-o", &name]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join(&name).is_file());
    let name = format!("{}é.rs", "y".repeat(250));
    let o = run_in(&dir, &["compile", "m.bg", "-o", &name]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(temp_files(&dir).is_empty());
}

/// A model whose run takes long (a chain of 60 cells, RK4 at a small fixed
/// step): a signal arrives in the middle of it.
#[cfg(unix)]
fn slow_case(name: &str) -> PathBuf {
    let dir = case(name);
    let mut text = String::from("Se F = 1\n");
    for i in 0..60 {
        let from = if i == 0 {
            "F".to_string()
        } else {
            format!("n{}", i - 1)
        };
        text.push_str(&format!(
            "1 v{i}\n0 n{i}\nI m{i} = 1\nR b{i} = 0.5\nC k{i} = 1e-2\n\
             {from} -> v{i}\nv{i} -> m{i}\nv{i} -> b{i}\nv{i} -> n{i}\nn{i} -> k{i}\n"
        ));
    }
    text.push_str("sim { t_end = 1e4, dt_out = 1, solver = rk4, max_step = 1e-2 }\n");
    std::fs::write(dir.join("slow.bg"), text).unwrap();
    dir
}

#[cfg(unix)]
fn signal(child: &std::process::Child, sig: &str) {
    let st = Command::new("kill")
        .args([sig, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(st.success());
}

/// `bgc run slow.bg -o out.csv` in `dir`, sent `signals` once it has run
/// for `after_ms`: its output when it ends.
#[cfg(unix)]
fn run_signalled(dir: &Path, after_ms: u64, signals: &[&str]) -> Output {
    let child = bgc()
        .current_dir(dir)
        .args(["run", "slow.bg", "-q", "-o", "out.csv"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(after_ms));
    for sig in signals {
        signal(&child, sig);
    }
    child.wait_with_output().unwrap()
}

#[cfg(unix)]
#[test]
fn sigterm_writes_the_results_so_far_and_exits_143() {
    let dir = slow_case("sigterm");
    let o = run_signalled(&dir, 300, &["-TERM"]);
    assert_eq!(o.status.code(), Some(143), "{}", stderr(&o));
    let text = std::fs::read_to_string(dir.join("out.csv")).unwrap();
    assert!(text.starts_with("t,"), "{text}");
    assert!(text.lines().count() >= 2);
    assert!(temp_files(&dir).is_empty(), "{:?}", temp_files(&dir));
}

#[cfg(unix)]
#[test]
fn a_second_signal_exits_at_once_and_leaves_no_temporary_file() {
    for (k, sig) in ["-INT", "-TERM", "-HUP"].into_iter().enumerate() {
        let dir = slow_case(&format!("second_signal_{k}"));
        let o = run_signalled(&dir, 200, &[sig, sig]);
        assert!(o.status.code().is_some(), "killed by the signal: {sig}");
        assert!(temp_files(&dir).is_empty(), "{sig}: {:?}", temp_files(&dir));
    }
}

#[cfg(unix)]
#[test]
fn other_catchable_signals_leave_no_temporary_file() {
    let dir = slow_case("quit_signal");
    let o = run_signalled(&dir, 200, &["-USR1"]);
    // 128 + SIGUSR1 (10 on Linux)
    assert!(o.status.code().is_some_and(|c| c > 128), "{:?}", o.status);
    assert!(temp_files(&dir).is_empty());
}

// ---- what is read

/// `bgc check` of a file with a virtual-memory cap, so that a reader that
/// does not stop fails fast instead of filling the machine.
#[cfg(unix)]
fn check_capped(dir: &Path, file: &str) -> Option<Output> {
    let mut cmd = Command::new("sh");
    cmd.current_dir(dir).arg("-c").arg(format!(
        "ulimit -v 4000000; exec '{}' check '{file}'",
        env!("CARGO_BIN_EXE_bgc")
    ));
    run_within(cmd, 5.0)
}

#[cfg(unix)]
fn import_of(dir: &Path, target: &str) -> Option<Output> {
    std::fs::write(
        dir.join("imp.bg"),
        format!("import \"{target}\"\n1 v\nI m = 1\nv -> m\n"),
    )
    .unwrap();
    check_capped(dir, "imp.bg")
}

#[cfg(unix)]
#[test]
fn special_files_are_not_read_as_models() {
    let dir = case("read_special");
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.bg")).unwrap();
    std::os::unix::fs::symlink("loop.bg", dir.join("loop.bg")).unwrap();
    std::fs::create_dir_all(dir.join("folder.bg")).unwrap();
    assert!(Command::new("mkfifo")
        .arg(dir.join("fifo.bg"))
        .status()
        .unwrap()
        .success());
    for (file, says) in [
        ("zero.bg", "not a regular file"),
        ("loop.bg", "symbolic link"),
        ("folder.bg", "is a folder"),
        ("fifo.bg", "not a regular file"),
    ] {
        let o = import_of(&dir, file).unwrap_or_else(|| panic!("import of {file} hangs"));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{file}: {err}");
        assert!(err.contains(file) && err.contains(says), "{file}: {err}");
        assert!(!err.contains("cannot find"), "{file}: {err}");
    }
    for (file, says) in [
        ("zero.bg", "not a regular file"),
        ("loop.bg", "symbolic link"),
        ("folder.bg", "is a folder"),
    ] {
        let o = check_capped(&dir, file).unwrap_or_else(|| panic!("check {file} hangs"));
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{file}: {err}");
        assert!(err.contains(file) && err.contains(says), "{file}: {err}");
    }
    // `bgc plot` of /dev/zero
    let mut cmd = Command::new("sh");
    cmd.current_dir(&dir).arg("-c").arg(format!(
        "ulimit -v 4000000; exec '{}' plot zero.bg -o z.svg",
        env!("CARGO_BIN_EXE_bgc")
    ));
    let o = run_within(cmd, 5.0).expect("bgc plot /dev/zero hangs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(4), "{err}");
    assert!(
        err.contains("zero.bg") && err.contains("not a regular file"),
        "{err}"
    );
    // a table that is /dev/zero
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.csv")).unwrap();
    std::fs::write(dir.join("tab.bg"), MODEL.replace("force.csv", "zero.csv")).unwrap();
    let o = check_capped(&dir, "tab.bg").expect("a table of /dev/zero hangs");
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("zero.csv") && err.contains("not a regular file"),
        "{err}"
    );
}

#[cfg(unix)]
#[test]
fn a_fifo_given_as_the_model_is_read_once() {
    let dir = case("read_fifo");
    let fifo = dir.join("in.bg");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    // one writer: a second open of the FIFO would wait for ever
    let writer = Command::new("sh")
        .current_dir(&dir)
        .arg("-c")
        .arg("cat m.bg > in.bg")
        .spawn()
        .unwrap();
    let mut cmd = bgc();
    cmd.current_dir(&dir)
        .args(["run", "in.bg", "-q", "-o", "x.csv"]);
    let o = run_within(cmd, 5.0);
    let _ = Command::new("sh")
        .current_dir(&dir)
        .arg("-c")
        .arg("exec 3<>in.bg; exec 3>&-")
        .status();
    drop(writer);
    let o = o.expect("a FIFO model is read twice");
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(dir.join("x.csv").is_file());
}

#[test]
fn files_over_the_size_limit_are_not_read() {
    let dir = case("read_big");
    // sparse: no disk space used, no time spent
    let big = std::fs::File::create(dir.join("big.bg")).unwrap();
    big.set_len(300 << 20).unwrap();
    let o = run_in(&dir, &["check", "big.bg"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("big.bg") && err.contains("MiB"), "{err}");
    let big = std::fs::File::create(dir.join("big.csv")).unwrap();
    big.set_len(100 << 20).unwrap();
    std::fs::write(dir.join("tab.bg"), MODEL.replace("force.csv", "big.csv")).unwrap();
    let o = run_in(&dir, &["check", "tab.bg"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("big.csv") && err.contains("MiB"), "{err}");
}

#[test]
fn imports_name_bg_files_and_binary_files_are_not_quoted() {
    let dir = case("read_kinds");
    std::fs::write(dir.join("notes.txt"), LIB).unwrap();
    std::fs::write(
        dir.join("imp.bg"),
        "import \"notes.txt\"\n1 v\nI m = half(2)\nv -> m\n",
    )
    .unwrap();
    let o = run_in(&dir, &["check", "imp.bg"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(err.contains("notes.txt") && err.contains(".bg"), "{err}");
    // binary content (a PNG's first bytes) is described, not quoted
    let png: &[u8] = b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0\x01\0SECRETBYTES";
    std::fs::write(dir.join("pic.bg"), png).unwrap();
    // Latin-1, no NUL: not UTF-8
    std::fs::write(dir.join("latin.bg"), b"param SECRETBYTES\xe9 = 1\n").unwrap();
    for file in ["pic.bg", "latin.bg"] {
        let o = run_in(&dir, &["check", file]);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(1), "{err}");
        assert!(
            err.contains(file) && !err.contains("SECRETBYTES") && !err.contains("IHDR"),
            "{err}"
        );
        assert!(err.contains("not a text file"), "{err}");
    }
    std::fs::write(dir.join("pic2.bg"), png).unwrap();
    std::fs::write(
        dir.join("imp2.bg"),
        "import \"pic2.bg\"\n1 v\nI m = 1\nv -> m\n",
    )
    .unwrap();
    let o = run_in(&dir, &["check", "imp2.bg"]);
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("pic2.bg") && !err.contains("SECRETBYTES"),
        "{err}"
    );
}

// ---- sizes bounded up front

#[test]
fn output_rows_are_bounded_before_the_run() {
    let dir = case("rows");
    // (1e12 - 0) / 1e-3 + 1 rows
    let o = run_in(
        &dir,
        &["run", "m.bg", "-q", "--t-end", "1e12", "--dt-out", "1e-3"],
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("1000000000000001") && err.contains("--max-rows"),
        "{err}"
    );
    // raised, it runs: 1 / 1e-5 + 1 rows
    let o = run_in(
        &dir,
        &["run", "m.bg", "-q", "--dt-out", "1e-5", "-o", "r.csv"],
    );
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    let o = run_in(
        &dir,
        &[
            "run",
            "m.bg",
            "-q",
            "--dt-out",
            "1e-5",
            "--max-rows",
            "1000",
            "-o",
            "r.csv",
        ],
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("100001") && err.contains("1000"), "{err}");
    let o = run_in(
        &dir,
        &["sweep", "m.bg", "-q", "--set", "k=1,2", "--dt-out", "1e-9"],
    );
    let err = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("1000000001") && err.contains("--max-rows"),
        "{err}"
    );
}

#[test]
fn sweep_runs_and_jobs_are_bounded_before_any_run() {
    let dir = case("runs");
    // each: the arguments after `sweep m.bg -q`, and what the message names
    let cases: [(&[&str], &[&str]); 5] = [
        (
            &["--set", "k=1..2:1000000000"],
            &["1000000000", "--max-runs"],
        ),
        // a product of grids: 2000 · 2000 · 2000
        (
            &[
                "--set",
                "k=1..2:2000",
                "--set",
                "a=1..2:2000",
                "--set",
                "b=1..2:2000",
            ],
            &["8000000000", "--max-runs"],
        ),
        (
            &["--set", "k=1..2", "--samples", "100000000000"],
            &["100000000000", "--max-runs"],
        ),
        (&["--set", "k=1..2:30", "--max-runs", "20"], &["30", "20"]),
        (
            &["--set", "k=1,2", "--jobs", "1000000"],
            &["1000000", "--jobs"],
        ),
    ];
    for (extra, named) in cases {
        let args: Vec<&str> = ["sweep", "m.bg", "-q"]
            .iter()
            .chain(extra)
            .copied()
            .collect();
        let o = run_in(&dir, &args);
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {err}");
        for n in named {
            assert!(err.contains(n), "{args:?}: {err}");
        }
    }
}
