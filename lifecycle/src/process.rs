//! A child process whose parent owns its whole life: started so that it cannot outlive the
//! parent, its output collected while it runs, stopped politely then firmly, always reaped.

use crate::LifecycleError;
use std::fmt;
use std::io::Read as _;
use std::os::unix::process::{CommandExt as _, ExitStatusExt as _};
use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Time between SIGTERM and SIGKILL when a process is stopped without being told otherwise
/// (and when a [`ManagedProcess`] is dropped): long enough for a role to end its loop and
/// release its iceoryx2 resources, short enough that a hung one does not hold up the run.
pub const STOP_GRACE: Duration = Duration::from_secs(3);

/// The exit code of a child that found, before exec, that its parent had already died (so
/// the parent-death signal could never reach it). Nobody normally reads it: the parent is
/// gone; a subreaper or init sees it.
pub const PARENT_GONE_EXIT_CODE: i32 = 121;

/// How often a waiting loop looks whether a child ended.
const POLL_INTERVAL: Duration = Duration::from_millis(5);

/// CPU time a child used, from the kernel's accounting at reap (`wait4`'s rusage).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CpuTimes {
    pub user_s: f64,
    pub system_s: f64,
}

impl CpuTimes {
    /// User + system seconds.
    pub fn total_s(&self) -> f64 {
        self.user_s + self.system_s
    }

    fn of(usage: &libc::rusage) -> Self {
        let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
        Self {
            user_s: s(usage.ru_utime),
            system_s: s(usage.ru_stime),
        }
    }
}

/// How a child ended, once reaped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Exit {
    /// `None` when the pid was no longer this process's child when waited for (something
    /// else reaped it, e.g. SIGCHLD ignored): it is gone, how it ended is unknown.
    pub status: Option<ExitStatus>,
    pub cpu: CpuTimes,
    /// CLOCK_MONOTONIC (the clock of `boresight_wire::monotonic_ns`, comparable across
    /// processes) when the end was first seen; 0 when the status is unknown.
    pub ended_mono_ns: u64,
}

impl Exit {
    const UNKNOWN: Exit = Exit {
        status: None,
        cpu: CpuTimes {
            user_s: 0.0,
            system_s: 0.0,
        },
        ended_mono_ns: 0,
    };

    /// Exited by itself with code 0.
    pub fn success(&self) -> bool {
        self.status.is_some_and(|s| s.success())
    }

    pub fn code(&self) -> Option<i32> {
        self.status.and_then(|s| s.code())
    }

    /// The signal that ended it.
    pub fn signal(&self) -> Option<i32> {
        self.status.and_then(|s| s.signal())
    }
}

/// "exit code 3", "signal 9" or "unknown status".
impl fmt::Display for Exit {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.code(), self.signal()) {
            (Some(c), _) => write!(f, "exit code {c}"),
            (None, Some(sig)) => write!(f, "signal {sig}"),
            _ => f.write_str("unknown status"),
        }
    }
}

/// A child process of this one.
///
/// The contract, step by step, and why:
/// - **spawn**: standard input is /dev/null (a role never reads it), standard error is
///   inherited (its log goes where ours goes), standard output is a pipe read to the end on
///   a thread of its own (a large report must never block the child on a full pipe).
///   Before exec the child sets `PR_SET_PDEATHSIG` = SIGTERM, so it is told to end when we
///   die, even by SIGKILL; then it compares `getppid()` with our pid taken before the fork
///   and exits ([`PARENT_GONE_EXIT_CODE`]) if they differ: we died between fork and prctl,
///   and the signal will never come. The kernel sends the signal when the *thread* that
///   spawned the child ends, so spawn from a thread that outlives the child (the main one).
/// - **poll / terminate / kill**: never signal a child already reaped (its pid may belong
///   to another process by then); an ended but unreaped child keeps its pid, so a poll
///   before each signal suffices.
/// - **stop** ([`stop_all`]): SIGTERM, so the role ends its loop and releases its iceoryx2
///   resources; after `grace`, SIGKILL for whatever still runs; then reap.
/// - **reap**: `wait4` (not `Child::wait`: it also gives the child's CPU time); interrupted
///   waits are retried.
/// - **drop**: stops (with [`STOP_GRACE`]) and reaps a child still running, and joins the
///   output thread: no child and no thread outlives its handle.
#[derive(Debug)]
pub struct ManagedProcess {
    name: String,
    pid: libc::pid_t,
    stdout: Option<JoinHandle<String>>,
    /// The thread copying a prefixed standard error (ends when the child's pipe closes).
    stderr: Option<JoinHandle<()>>,
    exit: Option<Exit>,
}

impl ManagedProcess {
    /// Starts `program args…` (see the type's contract); `name` is for messages.
    pub fn spawn(name: &str, program: &Path, args: &[String]) -> Result<Self, LifecycleError> {
        // SAFETY: the extra pre-exec step does nothing.
        unsafe { Self::spawn_inner(name, program, args, None, || Ok(())) }
    }

    /// As [`spawn`](Self::spawn), but its standard error is a pipe read on a thread of its
    /// own, each line written to ours behind `[NAME] ` (`[publisher 2] …`), so that the lines
    /// of several children on one terminal or journal say whose they are. A line is written
    /// whole, never interleaved with another child's.
    pub fn spawn_prefixed(
        name: &str,
        program: &Path,
        args: &[String],
    ) -> Result<Self, LifecycleError> {
        // SAFETY: the extra pre-exec step does nothing.
        unsafe { Self::spawn_inner(name, program, args, Some(format!("[{name}] ")), || Ok(())) }
    }

    /// As [`spawn`](Self::spawn), with `pre_exec` run in the child after the parent-death
    /// signal is set and just before exec (e.g. to pin it to a CPU). An error from it fails
    /// the spawn.
    ///
    /// # Safety
    /// `pre_exec` runs between fork and exec in a copy of a multi-threaded process: it must
    /// make only async-signal-safe calls (no allocation, no locks), as for
    /// [`std::os::unix::process::CommandExt::pre_exec`].
    pub unsafe fn spawn_with_pre_exec<F>(
        name: &str,
        program: &Path,
        args: &[String],
        pre_exec: F,
    ) -> Result<Self, LifecycleError>
    where
        F: FnMut() -> std::io::Result<()> + Send + Sync + 'static,
    {
        // SAFETY: the caller's guarantee, passed on.
        unsafe { Self::spawn_inner(name, program, args, None, pre_exec) }
    }

    /// Spawns with standard error inherited (`stderr_prefix` `None`) or prefixed line by line.
    ///
    /// # Safety
    /// As [`spawn_with_pre_exec`](Self::spawn_with_pre_exec).
    unsafe fn spawn_inner<F>(
        name: &str,
        program: &Path,
        args: &[String],
        stderr_prefix: Option<String>,
        mut pre_exec: F,
    ) -> Result<Self, LifecycleError>
    where
        F: FnMut() -> std::io::Result<()> + Send + Sync + 'static,
    {
        let spawn_error = |source| LifecycleError::Spawn {
            name: name.to_string(),
            source,
        };
        // SAFETY: getpid cannot fail.
        let parent = unsafe { libc::getpid() };
        let mut command = Command::new(program);
        command
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(if stderr_prefix.is_some() {
                Stdio::piped()
            } else {
                Stdio::inherit()
            });
        // SAFETY: between fork and exec only async-signal-safe calls: prctl, getppid, _exit,
        // and the caller's step, whose safety the caller guarantees.
        unsafe {
            command.pre_exec(move || {
                if libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) != 0 {
                    return Err(std::io::Error::last_os_error());
                }
                if libc::getppid() != parent {
                    libc::_exit(PARENT_GONE_EXIT_CODE);
                }
                pre_exec()
            });
        }
        let mut child = command.spawn().map_err(spawn_error)?;
        // The pid is reaped here, by wait4; `child` is only dropped (which neither waits
        // nor kills).
        let pid = child.id() as libc::pid_t;
        let mut out = child.stdout.take();
        let err = child.stderr.take();
        let stderr_thread = match (err, stderr_prefix) {
            (Some(err), Some(prefix)) => {
                Some(std::thread::Builder::new().spawn(move || {
                    use std::io::Write as _;
                    // One write under the lock: a line is never cut by another child's.
                    copy_prefixed(err, &prefix, |line| {
                        let _ = std::io::stderr().lock().write_all(line);
                    })
                }))
            }
            _ => None,
        };
        let reader = std::thread::Builder::new().spawn(move || {
            let mut s = String::new();
            if let Some(o) = out.as_mut() {
                let _ = o.read_to_string(&mut s);
            }
            s
        });
        let mut process = Self {
            name: name.to_string(),
            pid,
            stdout: None,
            stderr: None,
            exit: None,
        };
        let stderr_thread = match stderr_thread.transpose() {
            Ok(t) => t,
            Err(e) => {
                process.kill();
                process.reap();
                return Err(spawn_error(e));
            }
        };
        process.stderr = stderr_thread;
        match reader {
            Ok(handle) => {
                process.stdout = Some(handle);
                Ok(process)
            }
            Err(e) => {
                // Nobody would read its output: it must not run.
                process.kill();
                process.reap();
                Err(spawn_error(e))
            }
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }

    pub fn pid(&self) -> libc::pid_t {
        self.pid
    }

    /// How it ended, if it did (never blocks).
    pub fn poll(&mut self) -> Option<Exit> {
        self.wait(false)
    }

    /// SIGTERM, unless it already ended.
    pub fn terminate(&mut self) {
        self.signal(libc::SIGTERM);
    }

    /// SIGKILL, unless it already ended.
    pub fn kill(&mut self) {
        self.signal(libc::SIGKILL);
    }

    /// Waits up to `patience` for it to end by itself.
    pub fn wait_timeout(&mut self, patience: Duration) -> Option<Exit> {
        let deadline = Instant::now() + patience;
        while self.poll().is_none() && Instant::now() < deadline {
            std::thread::sleep(POLL_INTERVAL);
        }
        self.poll()
    }

    /// Blocks until it ended and reaps it.
    pub fn reap(&mut self) -> Exit {
        self.wait(true).unwrap_or(Exit::UNKNOWN)
    }

    /// The ladder on this one child: SIGTERM, up to `grace`, SIGKILL, reap.
    pub fn stop(&mut self, grace: Duration) -> Exit {
        stop_all(std::slice::from_mut(self), grace);
        self.reap()
    }

    /// Reaps it (blocking) and returns all it wrote to standard output (empty the second time).
    pub fn take_output(&mut self) -> String {
        self.reap();
        self.join_stderr();
        self.stdout
            .take()
            .and_then(|h| h.join().ok())
            .unwrap_or_default()
    }

    /// Waits up to `patience` for it to end by itself, then stops it (the ladder with
    /// `grace`); returns how it ended and its standard output.
    pub fn finish(&mut self, patience: Duration, grace: Duration) -> (Exit, String) {
        if self.wait_timeout(patience).is_none() {
            self.stop(grace);
        }
        let output = self.take_output();
        (self.reap(), output)
    }

    /// Waits for the copy of standard error to end (after the child ended: at once, unless a
    /// grandchild still holds the pipe).
    fn join_stderr(&mut self) {
        if let Some(h) = self.stderr.take() {
            let _ = h.join();
        }
    }

    fn signal(&mut self, signal: libc::c_int) {
        if self.poll().is_none() {
            // SAFETY: kill(2) on a child we have not reaped: the pid is still its own.
            unsafe { libc::kill(self.pid, signal) };
        }
    }

    fn wait(&mut self, block: bool) -> Option<Exit> {
        if self.exit.is_some() {
            return self.exit;
        }
        let flags = if block { 0 } else { libc::WNOHANG };
        loop {
            let mut status = 0;
            // SAFETY: an all-zero rusage is a valid value.
            let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
            // SAFETY: wait4 on our own child's pid, writing into locals we own.
            let r = unsafe { libc::wait4(self.pid, &mut status, flags, &mut usage) };
            if r == self.pid {
                self.exit = Some(Exit {
                    status: Some(ExitStatus::from_raw(status)),
                    cpu: CpuTimes::of(&usage),
                    ended_mono_ns: monotonic_ns(),
                });
            } else if r < 0 {
                if std::io::Error::last_os_error().kind() == std::io::ErrorKind::Interrupted {
                    continue;
                }
                // ECHILD: not our child any more; it is gone all the same.
                self.exit = Some(Exit::UNKNOWN);
            }
            return self.exit;
        }
    }
}

impl Drop for ManagedProcess {
    fn drop(&mut self) {
        if self.exit.is_none() {
            self.stop(STOP_GRACE);
        }
        if let Some(h) = self.stdout.take() {
            let _ = h.join();
        }
        self.join_stderr();
    }
}

/// Hands `from` to `write` line by line, each behind `prefix`; a last line without its
/// newline gets one. Bytes that are not UTF-8 pass as they are.
fn copy_prefixed(from: impl std::io::Read, prefix: &str, mut write: impl FnMut(&[u8])) {
    use std::io::BufRead as _;
    let mut from = std::io::BufReader::new(from);
    let mut line = Vec::new();
    loop {
        line.clear();
        match from.read_until(b'\n', &mut line) {
            Ok(0) | Err(_) => return,
            Ok(_) => {}
        }
        if line.last() != Some(&b'\n') {
            line.push(b'\n');
        }
        let mut whole = Vec::with_capacity(prefix.len() + line.len());
        whole.extend_from_slice(prefix.as_bytes());
        whole.extend_from_slice(&line);
        write(&whole);
    }
}

/// The ladder on several children at once: SIGTERM to all, up to `grace` for all to end,
/// SIGKILL to those still running, then reap every one. Children already ended are only
/// reaped.
pub fn stop_all(processes: &mut [ManagedProcess], grace: Duration) {
    for p in processes.iter_mut() {
        p.terminate();
    }
    let deadline = Instant::now() + grace;
    while Instant::now() < deadline && processes.iter_mut().any(|p| p.poll().is_none()) {
        std::thread::sleep(POLL_INTERVAL);
    }
    for p in processes.iter_mut() {
        p.kill();
    }
    for p in processes.iter_mut() {
        p.reap();
    }
}

fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes into the timespec we own; CLOCK_MONOTONIC is always
    // available on Linux.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    (ts.tv_sec as u64) * 1_000_000_000 + ts.tv_nsec as u64
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(name: &str, script: &str) -> ManagedProcess {
        let args = ["-c".to_string(), script.to_string()];
        ManagedProcess::spawn(name, Path::new("/bin/sh"), &args)
            .unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    #[test]
    fn exit_codes_and_signals_are_reported() {
        let ok = sh("ok", "exit 0").reap();
        assert!(ok.success());
        assert_eq!(ok.code(), Some(0));
        assert_eq!(ok.to_string(), "exit code 0");
        let failed = sh("failed", "exit 3").reap();
        assert!(!failed.success());
        assert_eq!(failed.code(), Some(3));
        assert_eq!(failed.to_string(), "exit code 3");
        let killed = sh("killed", "kill -9 $$").reap();
        assert!(!killed.success());
        assert_eq!(killed.signal(), Some(libc::SIGKILL));
        assert_eq!(killed.to_string(), "signal 9");
        assert!(killed.ended_mono_ns > 0);
    }

    #[test]
    fn standard_error_lines_get_the_prefix() {
        let text: &[u8] = b"first\nsecond, \xff not utf-8\nlast without newline";
        let mut lines = Vec::new();
        copy_prefixed(text, "[publisher 2] ", |l| lines.push(l.to_vec()));
        let lines: Vec<String> = lines
            .iter()
            .map(|l| String::from_utf8_lossy(l).into_owned())
            .collect();
        assert_eq!(
            lines,
            [
                "[publisher 2] first\n",
                "[publisher 2] second, \u{fffd} not utf-8\n",
                "[publisher 2] last without newline\n"
            ]
        );
        // A prefixed child still runs, and its stdout stays the result.
        let args = ["-c".to_string(), "echo out; echo err >&2".to_string()];
        let mut p =
            ManagedProcess::spawn_prefixed("sh 1", Path::new("/bin/sh"), &args).expect("spawn");
        let (exit, out) = p.finish(Duration::from_secs(60), STOP_GRACE);
        assert!(exit.success());
        assert_eq!(out, "out\n");
    }

    #[test]
    fn a_missing_program_is_a_spawn_error() {
        let r = ManagedProcess::spawn("nothing", Path::new("/nonexistent/boresight-x"), &[]);
        assert!(
            matches!(r, Err(LifecycleError::Spawn { ref name, .. }) if name == "nothing"),
            "{r:?}"
        );
    }

    #[test]
    fn standard_output_is_captured_whole() {
        let mut p = sh("talker", "echo starting; echo '{\"result\":42}'; echo done");
        let (exit, out) = p.finish(Duration::from_secs(60), STOP_GRACE);
        assert!(exit.success());
        assert_eq!(out, "starting\n{\"result\":42}\ndone\n");
        assert_eq!(crate::last_json_line(&out), Some("{\"result\":42}"));
        assert_eq!(p.take_output(), "", "the output is handed out once");
    }

    #[test]
    fn a_child_that_obeys_sigterm_ends_by_it() {
        // `exec`: the shell becomes the sleeper, so no grandchild keeps the pipe open.
        let mut p = sh("sleeper", "exec sleep 60");
        assert!(p.poll().is_none());
        let exit = p.stop(Duration::from_secs(60));
        assert_eq!(exit.signal(), Some(libc::SIGTERM));
    }

    #[test]
    fn a_child_ignoring_sigterm_gets_sigkill_after_the_grace() {
        let args = ["-c".to_string(), "exec sleep 60".to_string()];
        // SAFETY: signal(2) is async-signal-safe; an ignored signal stays ignored across exec.
        let mut p = unsafe {
            ManagedProcess::spawn_with_pre_exec("stubborn", Path::new("/bin/sh"), &args, || {
                libc::signal(libc::SIGTERM, libc::SIG_IGN);
                Ok(())
            })
        }
        .expect("spawn");
        let exit = p.stop(Duration::from_millis(200));
        assert_eq!(exit.signal(), Some(libc::SIGKILL));
    }

    #[test]
    fn several_children_are_stopped_together_and_reaped() {
        let mut all = vec![
            sh("a", "exec sleep 60"),
            sh("b", "exit 5"),
            sh("c", "exec sleep 60"),
        ];
        // b exits by itself: give it the time to, so that the stop finds it gone (on a
        // loaded machine the shell may not even have run yet; then the stop's SIGTERM wins).
        let start = std::time::Instant::now();
        let stat = format!("/proc/{}/stat", all[1].pid());
        while !std::fs::read_to_string(&stat).is_ok_and(|s| s.contains(") Z ")) {
            if start.elapsed() > Duration::from_secs(10) {
                break;
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        stop_all(&mut all, Duration::from_secs(60));
        let exits: Vec<Exit> = all.iter_mut().map(|p| p.reap()).collect();
        assert_eq!(exits[0].signal(), Some(libc::SIGTERM));
        assert_eq!(exits[1].code(), Some(5));
        assert_eq!(exits[2].signal(), Some(libc::SIGTERM));
    }

    #[test]
    fn dropping_a_running_child_stops_and_reaps_it() {
        let p = sh("dropped", "exec sleep 60");
        let pid = p.pid();
        drop(p);
        // Reaped: no zombie is left, so the pid no longer exists (nor is it our child).
        // SAFETY: waitpid with WNOHANG on a pid we spawned.
        let r = unsafe { libc::waitpid(pid, std::ptr::null_mut(), libc::WNOHANG) };
        assert_eq!(r, -1, "pid {pid} is still our child");
    }

    #[test]
    fn cpu_time_is_measured_at_reap() {
        // A busy loop of the shell itself, so the time is the child's own.
        let exit = sh("busy", "i=0; while [ $i -lt 200000 ]; do i=$((i+1)); done").reap();
        assert!(exit.success());
        assert!(exit.cpu.total_s() > 0.0, "{:?}", exit.cpu);
    }

    #[test]
    fn the_child_gets_sigterm_when_the_spawning_thread_ends() {
        // The parent-death signal follows the thread that forked: it fires here when the
        // spawning thread returns, without this process dying.
        let mut p = std::thread::spawn(|| sh("orphan", "exec sleep 60"))
            .join()
            .expect("spawning thread");
        let exit = p.reap();
        assert_eq!(exit.signal(), Some(libc::SIGTERM));
    }
}
