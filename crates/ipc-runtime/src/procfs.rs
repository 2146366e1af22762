//! What Linux's /proc says about a process: its state, parent, CPU time and resident memory.
//! The supervisor asks whether a child is stopped; drills and benchmarks find a supervisor's
//! children, watch their memory and CPU, and tell a live process from a zombie.

/// One process's `/proc/PID/stat`, the fields the stack reads.
#[derive(Debug, Clone, PartialEq)]
pub struct ProcStat {
    pub pid: u32,
    /// The command name (`comm`, at most 15 bytes of the binary's name).
    pub comm: String,
    /// `R` running, `S` sleeping, `T`/`t` stopped or traced, `Z` zombie, ...
    pub state: char,
    pub ppid: u32,
    /// User and system CPU time, in clock ticks ([`clock_ticks_per_s`]).
    pub cpu_ticks: u64,
    /// Resident set, in pages ([`page_size_bytes`]).
    pub rss_pages: u64,
}

impl ProcStat {
    pub fn is_stopped(&self) -> bool {
        matches!(self.state, 'T' | 't')
    }

    pub fn is_zombie(&self) -> bool {
        self.state == 'Z'
    }

    pub fn rss_bytes(&self) -> u64 {
        self.rss_pages * page_size_bytes()
    }

    pub fn cpu_s(&self) -> f64 {
        self.cpu_ticks as f64 / clock_ticks_per_s()
    }
}

/// Parses the text of `/proc/PID/stat`: `pid (comm) state ppid ...`, where `comm` may hold
/// spaces and parentheses (so the fields after it are found from the last `)`).
pub fn parse_stat(text: &str) -> Option<ProcStat> {
    let open = text.find('(')?;
    let close = text.rfind(')')?;
    let pid = text[..open].trim().parse().ok()?;
    let comm = text.get(open + 1..close)?.to_string();
    // Fields from 3 (state) on, numbered as proc(5) numbers them.
    let rest: Vec<&str> = text[close + 1..].split_whitespace().collect();
    let field = |n: usize| rest.get(n - 3).copied();
    let state = field(3)?.chars().next()?;
    let ppid = field(4)?.parse().ok()?;
    let utime: u64 = field(14)?.parse().ok()?;
    let stime: u64 = field(15)?.parse().ok()?;
    let rss_pages = field(24)?.parse::<i64>().ok()?.max(0) as u64;
    Some(ProcStat {
        pid,
        comm,
        state,
        ppid,
        cpu_ticks: utime + stime,
        rss_pages,
    })
}

/// The process's stat, or None when it does not exist (or /proc cannot be read).
pub fn stat(pid: u32) -> Option<ProcStat> {
    parse_stat(&std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?)
}

/// Whether `pid` names a process that is not a zombie.
pub fn is_alive(pid: u32) -> bool {
    stat(pid).is_some_and(|s| !s.is_zombie())
}

/// Every process whose parent is `pid`.
pub fn children_of(pid: u32) -> Vec<ProcStat> {
    let Ok(entries) = std::fs::read_dir("/proc") else {
        return Vec::new();
    };
    entries
        .flatten()
        .filter_map(|e| e.file_name().to_str()?.parse::<u32>().ok())
        .filter_map(stat)
        .filter(|s| s.ppid == pid)
        .collect()
}

/// The child of `parent` running the binary `name` (compared as `comm`, cut at 15 bytes).
pub fn child_named(parent: u32, name: &str) -> Option<ProcStat> {
    let comm: String = name.chars().take(15).collect();
    children_of(parent).into_iter().find(|s| s.comm == comm)
}

pub fn page_size_bytes() -> u64 {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_PAGESIZE) };
    if n > 0 {
        n as u64
    } else {
        4096
    }
}

pub fn clock_ticks_per_s() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let n = unsafe { libc::sysconf(libc::_SC_CLK_TCK) };
    if n > 0 {
        n as f64
    } else {
        100.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_a_comm_with_spaces_and_parentheses() {
        let text = "4242 (a (b) c) T 17 4242 4242 0 -1 4194560 100 0 0 0 \
                    31 9 0 0 20 0 1 0 12345 1000000 250 18446744073709551615";
        let s = parse_stat(text).unwrap();
        assert_eq!(s.pid, 4242);
        assert_eq!(s.comm, "a (b) c");
        assert_eq!(s.state, 'T');
        assert!(s.is_stopped());
        assert_eq!(s.ppid, 17);
        assert_eq!(s.cpu_ticks, 40);
        assert_eq!(s.rss_pages, 250);
        assert!(parse_stat("4242 (cut").is_none());
    }

    #[test]
    fn reads_this_process_and_finds_a_child() {
        let me = stat(std::process::id()).expect("our own stat");
        assert_eq!(me.pid, std::process::id());
        assert!(me.rss_bytes() > 0);
        let mut child = std::process::Command::new("sleep")
            .arg("5")
            .spawn()
            .expect("sleep");
        let found = child_named(std::process::id(), "sleep").map(|s| s.pid);
        let _ = child.kill();
        let _ = child.wait();
        assert_eq!(found, Some(child.id()));
        assert!(!is_alive(child.id()));
    }
}
