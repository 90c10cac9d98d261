//! Two "hosts" on one machine: two network namespaces joined by a veth
//! pair (10.23.0.1 for the RTC, 10.23.0.2 for the OBC, the endpoints of
//! deploy/graphs/sim_two_hosts.toml), and [`TwoHosts::on`], which runs a
//! shell script on one of them in a mount namespace of its own with a
//! private /dev/shm and /tmp/iceoryx2, so that no shared memory leaks
//! between the hosts: what crosses, crosses on the network. Everything is
//! removed on drop, also when a test fails; what a killed process left
//! (it never dropped) goes when the next one makes its hosts.
//!
//! It needs root, iproute2 and util-linux's `unshare`; [`TwoHosts::new`]
//! says why it cannot be made otherwise, which a test reports as its
//! reason to skip.

use std::process::Command;

/// The RTC's address on the pair.
pub const RTC_ADDRESS: &str = "10.23.0.1";
/// The OBC's address on the pair.
pub const OBC_ADDRESS: &str = "10.23.0.2";

/// Runs `ip ARGS`; the error has its stderr.
pub fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("`ip`: {e}"))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// The pid in the name of a [`TwoHosts`] namespace (`etna_2h_<pid>_…`).
fn owner_pid(namespace: &str) -> Option<u32> {
    namespace
        .strip_prefix("etna_2h_")?
        .split('_')
        .next()?
        .parse()
        .ok()
}

/// Deletes the namespaces of [`TwoHosts`] whose process is gone: one that
/// was killed (a benchmark stopped by SIGKILL, a test run aborted) never
/// dropped them, and each holds a veth pair and its addresses.
fn remove_stale_hosts() {
    let Ok(out) = Command::new("ip").args(["netns", "list"]).output() else {
        return;
    };
    for line in String::from_utf8_lossy(&out.stdout).lines() {
        let Some(name) = line.split_whitespace().next() else {
            continue;
        };
        if let Some(pid) = owner_pid(name) {
            if !std::path::Path::new(&format!("/proc/{pid}")).exists() {
                let _ = ip(&["netns", "del", name]);
            }
        }
    }
}

/// The two namespaces and the veth pair between them.
pub struct TwoHosts {
    /// The RTC's network namespace.
    pub rtc: String,
    /// The OBC's network namespace.
    pub obc: String,
    /// The RTC's end of the pair (in `rtc`): set it down to pull the cable.
    pub rtc_end: String,
}

impl TwoHosts {
    /// The hosts of one user (`tag`: a few letters, unique within the
    /// process), named by this process' pid.
    pub fn new(tag: &str) -> Result<Self, String> {
        let pid = std::process::id();
        let hosts = TwoHosts {
            rtc: format!("etna_2h_{pid}_{tag}_rtc"),
            obc: format!("etna_2h_{pid}_{tag}_obc"),
            rtc_end: format!("r{pid}{tag}"),
        };
        let obc_end = format!("o{pid}{tag}");
        remove_stale_hosts();
        let unshare = Command::new("unshare").arg("--version").output();
        if !unshare.is_ok_and(|o| o.status.success()) {
            return Err("no `unshare` (util-linux)".into());
        }
        ip(&["netns", "add", &hosts.rtc])?;
        ip(&["netns", "add", &hosts.obc])?;
        ip(&[
            "link",
            "add",
            &hosts.rtc_end,
            "type",
            "veth",
            "peer",
            "name",
            &obc_end,
        ])?;
        for (ns, end, address) in [
            (&hosts.rtc, &hosts.rtc_end, RTC_ADDRESS),
            (&hosts.obc, &obc_end, OBC_ADDRESS),
        ] {
            ip(&["link", "set", end, "netns", ns])?;
            ip(&[
                "-n",
                ns,
                "addr",
                "add",
                &format!("{address}/24"),
                "dev",
                end,
            ])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
            ip(&["-n", ns, "link", "set", end, "up"])?;
        }
        Ok(hosts)
    }

    /// `script` (sh) on host namespace `ns`, in a mount namespace of its
    /// own with a private /dev/shm and /tmp/iceoryx2.
    pub fn on(&self, ns: &str, script: &str) -> Command {
        let mut cmd = Command::new("ip");
        cmd.args([
            "netns",
            "exec",
            ns,
            "unshare",
            "-m",
            "--propagation",
            "private",
            "sh",
            "-c",
        ])
        .arg(format!(
            "mount -t tmpfs tmpfs /dev/shm && mkdir -p /tmp/iceoryx2 && \
             mount -t tmpfs tmpfs /tmp/iceoryx2 && {script}"
        ));
        cmd
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        // Deleting a namespace deletes its veth end, and with it the pair.
        let _ = ip(&["netns", "del", &self.rtc]);
        let _ = ip(&["netns", "del", &self.obc]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_owner_of_a_namespace_is_the_pid_in_its_name() {
        assert_eq!(owner_pid("etna_2h_29489_lb_rtc"), Some(29489));
        assert_eq!(owner_pid("etna_2h_7_p_obc"), Some(7));
        assert_eq!(owner_pid("etna_2h_x_p_obc"), None);
        assert_eq!(owner_pid("other_2h_7_p_obc"), None);
    }

    #[test]
    fn hosts_left_by_a_process_that_is_gone_are_removed() {
        // A pid that is no longer anyone's: a child that has been reaped.
        let mut child = Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let stale = format!("etna_2h_{dead}_st_rtc");
        if ip(&["netns", "add", &stale]).is_err() {
            eprintln!("stale-namespace test skipped: cannot add a network namespace here");
            return;
        }
        let listed = || {
            let out = Command::new("ip").args(["netns", "list"]).output().unwrap();
            String::from_utf8_lossy(&out.stdout)
                .lines()
                .any(|l| l.split_whitespace().next() == Some(stale.as_str()))
        };
        assert!(listed());
        let hosts = TwoHosts::new("st");
        let left = listed();
        let _ = ip(&["netns", "del", &stale]);
        assert!(!left, "{stale} survived TwoHosts::new");
        // This process's own hosts are not stale.
        if let Ok(h) = hosts {
            assert!(std::path::Path::new(&format!("/run/netns/{}", h.rtc)).exists());
        }
    }
}
