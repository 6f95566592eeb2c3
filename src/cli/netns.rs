//! Private network namespaces for the commands that open DDS participants themselves
//! (`brule trial --hil`, `brule soak`): no DDS traffic may leave the machine, so such a
//! command re-executes itself under `unshare --net` (as root, or with `--map-root-user`
//! where user namespaces are allowed) with `lo` up, and refuses with the reason when neither
//! works.

/// Set in the environment of the re-executed command, so that a namespace that still is not
/// private is refused instead of re-entered.
const HIL_NETNS_ENV: &str = "BRULE_HIL_NETNS";

/// `unshare` argument sets tried in order to make a private network namespace: as root, then
/// as an unprivileged user through a user namespace.
const UNSHARE_WAYS: [&[&str]; 2] = [&["--net"], &["--user", "--map-root-user", "--net"]];

/// The shell run inside the new namespace: `lo` up (with multicast, so DDS discovery is
/// quick), then the command itself.
const IN_NETNS: &str =
    "ip link set lo up && (ip link set lo multicast on || true) && exec \"$0\" \"$@\"";

/// Makes sure a command that opens DDS participants (`brule trial --hil`, `brule soak`) runs
/// in a private network namespace: `Ok(())` if this process is in one; otherwise re-executes
/// it in a new one (does not return on success) or says why it cannot. `command` and `what`
/// name the subcommand and the option that needs it in the messages.
pub fn enter_private_netns(command: &str, what: &str) -> anyhow::Result<()> {
    let Err(why) = crate::ros::netns::check_private_loopback_netns() else {
        return Ok(());
    };
    if std::env::var_os(HIL_NETNS_ENV).is_some() {
        anyhow::bail!(
            "{what}: the network namespace made for the {command} is not private ({why}); \
             nothing was run"
        );
    }
    let exe = super::self_exe::brule_executable(command)?;
    let args: Vec<std::ffi::OsString> = std::env::args_os().skip(1).collect();
    let mut tried = Vec::new();
    for way in UNSHARE_WAYS {
        // A probe first: a failed exec would leave nothing to report the error with.
        let probe = std::process::Command::new("unshare")
            .args(way)
            .args(["sh", "-c", "ip link set lo up"])
            .stdout(std::process::Stdio::null())
            .output();
        match probe {
            Ok(o) if o.status.success() => {
                use std::os::unix::process::CommandExt as _;
                let e = std::process::Command::new("unshare")
                    .args(way)
                    .args(["sh", "-c", IN_NETNS])
                    .arg(&exe)
                    .args(&args)
                    .env(HIL_NETNS_ENV, "1")
                    .exec();
                anyhow::bail!(
                    "{what}: cannot re-run the {command} under `unshare {}`: {e}",
                    way.join(" ")
                );
            }
            Ok(o) => tried.push(format!(
                "`unshare {}`: {}",
                way.join(" "),
                String::from_utf8_lossy(&o.stderr).trim()
            )),
            Err(e) => tried.push(format!("`unshare {}`: {e}", way.join(" "))),
        }
    }
    anyhow::bail!(
        "{what} keeps DDS inside a private network namespace so that no traffic leaves this \
         machine, and could not create one ({}). Run it as root, or inside one: \
         unshare -n sh -c 'ip link set lo up && brule {command} ...'",
        tried.join("; ")
    )
}
