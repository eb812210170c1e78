//! Running an external program (LIGGGHTS, YADE, …) the same way for every bridge: in a
//! working directory, its stdout and stderr captured line by line into a log file and
//! handed to a callback (for progress), with an optional timeout, and a clear
//! [`Error::External`] with the tail of the log when the program is missing, fails,
//! crashes or runs too long. When the stop flag is set (SIGINT/SIGTERM, see
//! [`crate::engines::stop_flag`]) the program is terminated like at a timeout and the
//! run is an [`Error::Interrupted`].

use crate::error::{Error, Result};
use crate::output::AtomicFile;
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// Lines of log shown in error messages.
pub const TAIL_LINES: usize = 30;

/// An external program to run.
#[derive(Debug, Clone)]
pub struct External {
    /// Program name (looked up on PATH) or path.
    pub program: String,
    pub args: Vec<String>,
    /// Working directory (must exist).
    pub cwd: PathBuf,
    /// Where the combined stdout + stderr is written (committed when the program ends,
    /// also on failure).
    pub log: PathBuf,
    /// Kill the program after this long.
    pub timeout: Option<Duration>,
    /// Extra environment variables.
    pub env: Vec<(String, String)>,
    /// What to tell the user when the program is not installed.
    pub install_hint: String,
    /// Terminate the program once this is non-zero (a signal's number); the process's
    /// flag by default ([`crate::engines::stop_flag`]).
    pub stop: Option<std::sync::Arc<std::sync::atomic::AtomicUsize>>,
}

/// A finished run.
#[derive(Debug, Clone)]
pub struct Finished {
    /// Combined stdout + stderr, in arrival order.
    pub output: String,
    pub wall_time: Duration,
}

impl External {
    pub fn new(
        program: impl Into<String>,
        cwd: impl Into<PathBuf>,
        log: impl Into<PathBuf>,
    ) -> Self {
        Self {
            program: program.into(),
            args: Vec::new(),
            cwd: cwd.into(),
            log: log.into(),
            timeout: None,
            env: Vec::new(),
            install_hint: String::new(),
            stop: crate::engines::stop_flag(),
        }
    }

    /// The command line, for messages.
    pub fn command_line(&self) -> String {
        std::iter::once(self.program.as_str())
            .chain(self.args.iter().map(String::as_str))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// Run to completion, calling `on_line` for every output line. A non-zero exit, a
    /// signal or the timeout is an [`Error::External`] with the log tail.
    pub fn run(&self, on_line: &mut dyn FnMut(&str)) -> Result<Finished> {
        let start = Instant::now();
        let mut cmd = Command::new(&self.program);
        cmd.args(&self.args)
            .current_dir(&self.cwd)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        for (k, v) in &self.env {
            cmd.env(k, v);
        }
        // ETXTBSY: the program file was just written and another thread's fork still
        // holds it open for writing; that clears within milliseconds
        let mut spawned = cmd.spawn();
        for _ in 0..20 {
            match &spawned {
                Err(e) if e.raw_os_error() == Some(26) => {
                    std::thread::sleep(Duration::from_millis(50));
                    spawned = cmd.spawn();
                }
                _ => break,
            }
        }
        let mut child = spawned.map_err(|e| {
            let message = if e.kind() == std::io::ErrorKind::NotFound {
                format!(
                    "`{}` not found (is it installed and on PATH?){}",
                    self.program,
                    if self.install_hint.is_empty() {
                        String::new()
                    } else {
                        format!("; {}", self.install_hint)
                    }
                )
            } else {
                format!("cannot start `{}`: {e}", self.command_line())
            };
            Error::External {
                program: self.program.clone(),
                message,
                log_tail: String::new(),
            }
        })?;
        let (tx, rx) = mpsc::channel::<String>();
        let mut readers = Vec::new();
        if let Some(out) = child.stdout.take() {
            let tx = tx.clone();
            readers.push(std::thread::spawn(move || {
                for line in BufReader::new(out).lines().map_while(|l| l.ok()) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            }));
        }
        if let Some(err) = child.stderr.take() {
            let tx = tx.clone();
            readers.push(std::thread::spawn(move || {
                for line in BufReader::new(err).lines().map_while(|l| l.ok()) {
                    if tx.send(line).is_err() {
                        break;
                    }
                }
            }));
        }
        drop(tx);
        let mut log = AtomicFile::create(&self.log)?;
        let mut output = String::new();
        let mut timed_out = false;
        let mut stopped_by = 0usize;
        // after the timeout: SIGTERM (lets mpirun stop its ranks), SIGKILL 3 s later, and
        // stop waiting for the pipes 2 s after that (a grandchild may keep them open)
        let mut term_at: Option<Instant> = None;
        let mut killed_at: Option<Instant> = None;
        loop {
            match rx.recv_timeout(Duration::from_millis(100)) {
                Ok(line) => {
                    let _ = writeln!(log, "{line}");
                    output.push_str(&line);
                    output.push('\n');
                    on_line(&line);
                }
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
            }
            let sig = crate::engines::signal_of(self.stop.as_ref());
            let late = self.timeout.is_some_and(|t| start.elapsed() > t);
            if (late || sig != 0) && term_at.is_none() {
                if sig != 0 {
                    stopped_by = sig;
                } else {
                    timed_out = true;
                }
                term_at = Some(Instant::now());
                let _ = Command::new("kill")
                    .args(["-TERM", &child.id().to_string()])
                    .stdout(Stdio::null())
                    .stderr(Stdio::null())
                    .status();
            }
            if let Some(t0) = term_at
                && killed_at.is_none()
                && t0.elapsed() > Duration::from_secs(3)
            {
                let _ = child.kill();
                killed_at = Some(Instant::now());
            }
            if let Some(k) = killed_at
                && k.elapsed() > Duration::from_secs(2)
            {
                break;
            }
        }
        if killed_at.is_none() {
            for r in readers {
                let _ = r.join();
            }
        }
        let status = child.wait().map_err(|e| Error::External {
            program: self.program.clone(),
            message: format!("cannot wait for `{}`: {e}", self.command_line()),
            log_tail: crate::engines::tail_lines(&output, TAIL_LINES),
        })?;
        log.commit()?;
        let wall_time = start.elapsed();
        let fail = |message: String| Error::External {
            program: self.program.clone(),
            message: format!(
                "{message} (command: {}; log: {})",
                self.command_line(),
                self.log.display()
            ),
            log_tail: crate::engines::tail_lines(&output, TAIL_LINES),
        };
        // (a terminal's Ctrl-C reaches the program too, which may end before the loop
        // above saw the flag)
        if stopped_by == 0 {
            stopped_by = crate::engines::signal_of(self.stop.as_ref());
        }
        if stopped_by != 0 {
            return Err(Error::Interrupted(format!(
                "{} stopped by {} after {:.1} s (command: {}; log: {}); it starts again from the beginning when the command is repeated",
                self.program,
                crate::engines::signal_name(stopped_by),
                wall_time.as_secs_f64(),
                self.command_line(),
                self.log.display()
            )));
        }
        if timed_out {
            return Err(fail(format!(
                "killed after the timeout of {:.1} s",
                self.timeout.map(|t| t.as_secs_f64()).unwrap_or(0.0)
            )));
        }
        if !status.success() {
            #[cfg(unix)]
            {
                use std::os::unix::process::ExitStatusExt;
                if let Some(sig) = status.signal() {
                    return Err(fail(format!("crashed (killed by signal {sig})")));
                }
            }
            return Err(fail(format!(
                "exited with status {}",
                status
                    .code()
                    .map(|c| c.to_string())
                    .unwrap_or_else(|| "?".into())
            )));
        }
        Ok(Finished { output, wall_time })
    }
}

/// The combined stdout + stderr of `program args` run with no input in a scratch
/// directory, or `None` when it cannot start or takes longer than `timeout` (then it is
/// killed). Its exit status is ignored: for version banners (`liggghts -h`, `yade
/// --version`).
pub fn probe_output(program: &str, args: &[&str], timeout: Duration) -> Option<String> {
    let dir = tempfile::tempdir().ok()?;
    let mut child = Command::new(program)
        .args(args)
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .ok()?;
    let start = Instant::now();
    loop {
        match child.try_wait() {
            Ok(Some(_)) => break,
            Ok(None) if start.elapsed() > timeout => {
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            Err(_) => return None,
        }
    }
    let out = child.wait_with_output().ok()?;
    let mut text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.push_str(&String::from_utf8_lossy(&out.stderr));
    Some(text)
}

/// Find `program` on PATH (or accept it as a path); `None` when absent.
pub fn which(program: &str) -> Option<PathBuf> {
    crate::output::view::find_program(program)
}

/// Format a float for STL/deck text: a representation that reads back bit-identical
/// (Rust's shortest round-trip digits), plain unless the exponent form is more than two
/// characters shorter.
pub fn fmt_f64(x: f64) -> String {
    let plain = format!("{x}");
    let exp = format!("{x:e}");
    if plain.len() <= exp.len() + 2 {
        plain
    } else {
        exp
    }
}

#[cfg(test)]
mod fmt_tests {
    use super::fmt_f64;

    #[test]
    fn floats_round_trip() {
        for x in [0.002, 1e-7, 2e11, 0.000666666666666667, -0.0388675] {
            assert_eq!(fmt_f64(x).parse::<f64>().unwrap(), x);
        }
    }
}
