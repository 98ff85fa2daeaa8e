//! OS confinement of SUMO's writes with Landlock.
//!
//! The allowlist checker ([`super::check_routes`], [`super::check_net`]) keeps output-naming
//! settings out of users' files; this is the second, independent wall: even if a file that
//! names an output slipped through (a SUMO feature the checker does not know, a bug), the
//! kernel refuses to let the confined process create, write, truncate, rename or remove
//! anything outside its run directory.
//!
//! Landlock is used in its "handled rights" model: the ruleset *handles* every write-type
//! filesystem right of ABI 3 and grants them back only beneath the run directory (and
//! `WriteFile`/`Truncate` on `/dev/null`). Rights it does not handle — reading, listing
//! directories, executing — stay as they were, so SUMO can still read its `SUMO_HOME` data,
//! the Python runtime and shared libraries.

use std::fmt;
use std::io;
use std::path::{Path, PathBuf};

use ::landlock::{
    AccessFs, BitFlags, CompatLevel, Compatible, PathBeneath, PathFd, Ruleset, RulesetAttr,
    RulesetCreated, RulesetCreatedAttr, RulesetStatus, ABI,
};

/// The oldest Landlock ABI that can confine writes *completely*: ABI 1 and 2 cannot refuse
/// truncation (`open(O_TRUNC)`, `truncate(2)`), so a process confined with them could still
/// empty any file it may open for writing, e.g. the server's SQLite store. ABI 3 is Linux 6.2.
const REQUIRED_ABI: ABI = ABI::V3;

/// The number the kernel reports for [`REQUIRED_ABI`] (for messages and the early check).
const REQUIRED_ABI_NUMBER: i32 = 3;

/// Files outside the run directory that a confined program may still open for writing.
/// SUMO (and the C and Python runtimes under libsumo) may open `/dev/null` to discard output;
/// writing there cannot change any file.
const WRITABLE_DEVICES: &[&str] = &["/dev/null"];

/// Why writes could not be confined.
///
/// [`ConfineError::Unsupported`] is the best-effort case: the kernel has no (or too old a)
/// Landlock. Nothing was restricted then, and the caller decides whether to run SUMO
/// unconfined (relying on the allowlist checker alone) or to refuse the run. The other
/// variants are failures on a kernel that has Landlock.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfineError {
    /// The running kernel cannot confine writes: Landlock is not built in, disabled at boot,
    /// or older than ABI 3. No restriction was applied.
    #[error(
        "this kernel cannot confine SUMO's writes with Landlock ({reason}); no restriction was \
         applied (Landlock ABI {REQUIRED_ABI_NUMBER}, Linux 6.2 or newer, is needed)"
    )]
    Unsupported {
        /// What the kernel reported.
        reason: LandlockAbsence,
    },
    /// The directory to allow (or an allowed device) could not be opened.
    #[error("cannot open {} to grant writes beneath it: {source}", path.display())]
    Open {
        /// The path that could not be opened.
        path: PathBuf,
        /// The underlying error (e.g. the directory does not exist).
        #[source]
        source: io::Error,
    },
    /// Landlock refused to build or enforce the ruleset.
    #[error("Landlock refused to confine writes: {0}")]
    Landlock(#[from] ::landlock::RulesetError),
    /// The ruleset was accepted but the kernel reported it as not (fully) enforced; the
    /// process may be only partly confined.
    #[error("Landlock reported the write confinement as {status}, not fully enforced")]
    NotEnforced {
        /// The status the kernel reported.
        status: &'static str,
    },
}

/// Why the kernel has no usable Landlock (see [`ConfineError::Unsupported`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LandlockAbsence {
    /// The kernel was built without Landlock (`ENOSYS`).
    NotImplemented,
    /// Landlock is built in but not enabled (`EOPNOTSUPP`, e.g. missing from `lsm=`).
    NotEnabled,
    /// Landlock is available with this ABI, which is older than ABI 3.
    TooOld(i32),
}

impl fmt::Display for LandlockAbsence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::NotImplemented => f.write_str("Landlock is not built into the kernel"),
            Self::NotEnabled => f.write_str("Landlock is built in but not enabled at boot"),
            Self::TooOld(abi) => write!(f, "the kernel offers only Landlock ABI {abi}"),
        }
    }
}

impl From<ConfineError> for io::Error {
    /// Lets a [`std::os::unix::process::CommandExt::pre_exec`] hook use `?`: the spawn then
    /// fails with this error and the program is never started unconfined.
    fn from(e: ConfineError) -> Self {
        io::Error::new(io::ErrorKind::PermissionDenied, e)
    }
}

/// The Landlock ABI version of the running kernel, or why it has none.
///
/// Asked directly of the kernel (`landlock_create_ruleset` with the version flag) so that an
/// absent Landlock is reported as such before any ruleset is built.
pub fn landlock_abi() -> Result<i32, LandlockAbsence> {
    // LANDLOCK_CREATE_RULESET_VERSION: with a null attribute and size 0, the call returns the
    // highest ABI version instead of creating a ruleset.
    const LANDLOCK_CREATE_RULESET_VERSION: libc::c_uint = 1;
    // SAFETY: this form of the call reads no memory and creates no file descriptor.
    let v = unsafe {
        libc::syscall(
            libc::SYS_landlock_create_ruleset,
            std::ptr::null::<libc::c_void>(),
            0usize,
            LANDLOCK_CREATE_RULESET_VERSION,
        )
    };
    if v >= 0 {
        return Ok(v as i32);
    }
    match io::Error::last_os_error().raw_os_error() {
        Some(libc::EOPNOTSUPP) => Err(LandlockAbsence::NotEnabled),
        _ => Err(LandlockAbsence::NotImplemented),
    }
}

/// Every write-type right Landlock ABI 3 knows: creating any kind of file, writing, truncating,
/// removing, linking/renaming across directories.
fn write_rights() -> BitFlags<AccessFs> {
    AccessFs::from_write(REQUIRED_ABI)
}

/// A write confinement prepared in advance and applied later with [`WriteConfinement::enforce`].
///
/// Preparing opens the directory and builds the kernel ruleset, which allocates and may fail
/// with a readable error; enforcing is two system calls (`prctl(PR_SET_NO_NEW_PRIVS)` and
/// `landlock_restrict_self`) plus a `dup`. That split matters in a
/// [`pre_exec`](std::os::unix::process::CommandExt::pre_exec) hook, which runs in the forked
/// child of a multi-threaded parent where as little as possible should happen: prepare in the
/// parent, enforce in the hook.
#[derive(Debug)]
pub struct WriteConfinement {
    ruleset: RulesetCreated,
    dir: PathBuf,
}

impl WriteConfinement {
    /// Builds (but does not apply) a ruleset that allows writes only beneath `dir`.
    ///
    /// `dir` must exist; symbolic links in it are resolved now, so later changes to them do not
    /// move the allowed area. Fails with [`ConfineError::Unsupported`] when the kernel cannot
    /// confine writes, before anything is changed.
    pub fn new(dir: &Path) -> Result<Self, ConfineError> {
        match landlock_abi() {
            Ok(abi) if abi >= REQUIRED_ABI_NUMBER => {}
            Ok(abi) => {
                return Err(ConfineError::Unsupported {
                    reason: LandlockAbsence::TooOld(abi),
                })
            }
            Err(reason) => return Err(ConfineError::Unsupported { reason }),
        }
        let open = |path: &Path| {
            PathFd::new(path).map_err(|e| ConfineError::Open {
                path: path.to_path_buf(),
                source: match e {
                    ::landlock::PathFdError::OpenCall { source, .. } => source,
                    other => io::Error::other(other.to_string()),
                },
            })
        };
        let all = write_rights();
        // A hard requirement: on a kernel that lacks any of these rights the ruleset must not
        // silently drop it (best-effort mode would, leaving e.g. truncation unconfined).
        let mut ruleset = Ruleset::default()
            .set_compatibility(CompatLevel::HardRequirement)
            .handle_access(all)?
            .create()?
            .add_rule(PathBeneath::new(open(dir)?, all))?;
        // Devices are not directories: only the rights that apply to a file can be granted.
        let file_rights = all & AccessFs::from_file(REQUIRED_ABI);
        for dev in WRITABLE_DEVICES {
            let dev = Path::new(dev);
            if dev.exists() {
                ruleset = ruleset.add_rule(PathBeneath::new(open(dev)?, file_rights))?;
            }
        }
        Ok(Self {
            ruleset,
            dir: dir.to_path_buf(),
        })
    }

    /// The directory beneath which writes stay allowed.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Applies the confinement to the calling thread, everything it starts afterwards, and
    /// every program it executes. It cannot be undone.
    ///
    /// Also sets `no_new_privs` (Landlock requires it for unprivileged callers), so set-uid
    /// programs executed afterwards do not gain privileges. Can be called more than once (each
    /// call stacks the same ruleset again, which changes nothing). Threads that already run
    /// elsewhere in the process are *not* confined (the "all threads" flag needs Landlock ABI
    /// 8), so call this in a single-threaded process or in a `pre_exec` hook.
    pub fn enforce(&self) -> Result<(), ConfineError> {
        // restrict_self consumes the ruleset; a duplicate of its descriptor keeps `self`
        // usable for the next child.
        let ruleset = self
            .ruleset
            .try_clone()
            .map_err(|source| ConfineError::Open {
                path: self.dir.clone(),
                source,
            })?;
        let status = ruleset.restrict_self()?;
        match status.ruleset {
            RulesetStatus::FullyEnforced => Ok(()),
            RulesetStatus::PartiallyEnforced => Err(ConfineError::NotEnforced {
                status: "partially enforced",
            }),
            _ => Err(ConfineError::NotEnforced {
                status: "not enforced",
            }),
        }
    }
}

/// Confines the calling thread (and the threads and processes it starts afterwards, and what
/// they execute) so that it can create, write, truncate, rename or remove files only beneath
/// `dir`; `/dev/null` stays writable.
///
/// Reading and executing anything stays allowed, and so does writing to file descriptors that
/// were open before (stdout, stderr, pipes): Landlock checks rights when a file is opened.
/// Network access is not restricted. The restriction cannot be lifted.
///
/// Meant for the child side of a spawn:
///
/// ```no_run
/// use std::os::unix::process::CommandExt;
/// let run_dir = std::path::Path::new("/srv/runs/42");
/// let mut cmd = std::process::Command::new("sumo");
/// cmd.arg("-c").arg(run_dir.join("run.sumocfg"));
/// // SAFETY: the hook only opens a directory and makes Landlock system calls.
/// unsafe {
///     cmd.pre_exec(move || Ok(lcsim::confine::restrict_writes_to(run_dir)?));
/// }
/// ```
///
/// When several children are spawned from a multi-threaded parent, prefer
/// [`WriteConfinement::new`] in the parent and [`WriteConfinement::enforce`] in the hook.
///
/// Best effort: on a kernel without Landlock ABI 3 this returns
/// [`ConfineError::Unsupported`] and restricts nothing; the caller decides whether to go on
/// unconfined. It never reports success without the kernel enforcing the rules.
pub fn restrict_writes_to(dir: &Path) -> Result<(), ConfineError> {
    WriteConfinement::new(dir)?.enforce()
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::process::CommandExt;
    use std::process::Command;

    #[test]
    fn this_kernel_has_a_landlock_able_to_confine_writes() {
        let abi = landlock_abi().expect("Landlock available");
        assert!(abi >= REQUIRED_ABI_NUMBER, "ABI {abi}");
    }

    #[test]
    fn a_missing_directory_is_reported_not_ignored() {
        let err = WriteConfinement::new(Path::new("/nonexistent/lcsim-confine")).unwrap_err();
        assert!(matches!(err, ConfineError::Open { .. }), "{err}");
        assert!(
            err.to_string().contains("/nonexistent/lcsim-confine"),
            "{err}"
        );
    }

    /// A confined shell can write inside the directory but not beside it: confinement is
    /// applied to a child, so the test process itself stays unconfined.
    #[test]
    fn a_confined_child_writes_only_beneath_the_directory() {
        let top = tempfile::tempdir().unwrap();
        let inside = top.path().join("run");
        std::fs::create_dir(&inside).unwrap();
        let outside = top.path().join("outside.txt");
        std::fs::write(&outside, "keep me").unwrap();
        let conf = WriteConfinement::new(&inside).unwrap();
        let script = format!(
            "echo in > '{i}/a.txt' && mkdir '{i}/d' && rm '{i}/a.txt' && echo x > /dev/null; \
             echo bad > '{o}' || echo refused-write; true > '{o}' || echo refused-truncate; \
             echo new > '{t}/new.txt' || echo refused-create; rm '{o}' || echo refused-remove",
            i = inside.display(),
            o = outside.display(),
            t = top.path().display(),
        );
        let mut cmd = Command::new("sh");
        cmd.arg("-c").arg(&script);
        // SAFETY: enforce only duplicates a descriptor and makes two system calls.
        unsafe {
            cmd.pre_exec(move || Ok(conf.enforce()?));
        }
        let out = cmd.output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        for word in [
            "refused-write",
            "refused-truncate",
            "refused-create",
            "refused-remove",
        ] {
            assert!(stdout.contains(word), "{word} missing: {stdout}");
        }
        assert!(inside.join("d").is_dir());
        assert!(!inside.join("a.txt").exists());
        assert!(!top.path().join("new.txt").exists());
        assert_eq!(std::fs::read_to_string(&outside).unwrap(), "keep me");
    }
}
