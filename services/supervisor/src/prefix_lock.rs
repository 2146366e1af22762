//! One supervisor per iceoryx2 prefix.
//!
//! Two stacks on one prefix would share topics and remove each other's files at stop, and a
//! supervisor can only sweep what a dead run left when it knows no other supervisor is
//! starting the same prefix. The claim is an abstract Unix socket named after the prefix: the
//! kernel frees it the instant its holder dies, however it dies, and it leaves no file behind.

use std::os::fd::AsRawFd;
use std::os::linux::net::SocketAddrExt;
use std::os::unix::net::{SocketAddr, UnixListener, UnixStream};

/// Why a prefix could not be claimed.
#[derive(Debug, thiserror::Error)]
pub enum PrefixLockError {
    #[error(
        "another supervisor{} runs a stack on the iceoryx2 prefix `{prefix}`: stop it first, \
         or give this stack its own prefix (SEEING_EYE_IPC_PREFIX, or [stack] ipc_prefix)",
        .holder_pid.map(|p| format!(" (pid {p})")).unwrap_or_default()
    )]
    Held {
        prefix: String,
        holder_pid: Option<i32>,
    },
    #[error("cannot claim the iceoryx2 prefix `{prefix}`: {source}")]
    Io {
        prefix: String,
        #[source]
        source: std::io::Error,
    },
}

/// Held while this process owns the prefix; dropping it (or dying) releases it.
#[derive(Debug)]
pub struct PrefixLock {
    _listener: UnixListener,
    prefix: String,
}

impl PrefixLock {
    fn name(prefix: &str) -> String {
        format!("seeing-eye/supervisor/{prefix}")
    }

    /// Claims `prefix`, or says who holds it.
    pub fn acquire(prefix: &str) -> Result<Self, PrefixLockError> {
        let io = |source| PrefixLockError::Io {
            prefix: prefix.to_string(),
            source,
        };
        let addr = SocketAddr::from_abstract_name(Self::name(prefix)).map_err(io)?;
        match UnixListener::bind_addr(&addr) {
            Ok(listener) => Ok(Self {
                _listener: listener,
                prefix: prefix.to_string(),
            }),
            Err(e) if e.kind() == std::io::ErrorKind::AddrInUse => Err(PrefixLockError::Held {
                prefix: prefix.to_string(),
                holder_pid: holder_pid(&addr),
            }),
            Err(e) => Err(io(e)),
        }
    }

    pub fn prefix(&self) -> &str {
        &self.prefix
    }
}

/// The pid of the process listening on `addr`, from the kernel's peer credentials (recorded
/// at listen(), so no accept is needed on the other side).
fn holder_pid(addr: &SocketAddr) -> Option<i32> {
    let stream = UnixStream::connect_addr(addr).ok()?;
    let mut cred = libc::ucred {
        pid: 0,
        uid: 0,
        gid: 0,
    };
    let mut len = std::mem::size_of::<libc::ucred>() as libc::socklen_t;
    // SAFETY: getsockopt writes at most `len` bytes into `cred`, a ucred as SO_PEERCRED wants.
    let rc = unsafe {
        libc::getsockopt(
            stream.as_raw_fd(),
            libc::SOL_SOCKET,
            libc::SO_PEERCRED,
            (&mut cred as *mut libc::ucred).cast(),
            &mut len,
        )
    };
    (rc == 0 && cred.pid > 0).then_some(cred.pid)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_claim_names_the_holder_and_a_released_prefix_is_free() {
        let prefix = format!("prefix_lock_test_{}_", std::process::id());
        let first = PrefixLock::acquire(&prefix).unwrap();
        match PrefixLock::acquire(&prefix) {
            Err(PrefixLockError::Held { holder_pid, .. }) => {
                assert_eq!(holder_pid, Some(std::process::id() as i32))
            }
            other => panic!("second claim: {other:?}"),
        }
        // Another prefix is independent.
        let other = PrefixLock::acquire(&format!("{prefix}other_")).unwrap();
        drop(first);
        PrefixLock::acquire(&prefix).expect("released with its holder");
        drop(other);
    }
}
