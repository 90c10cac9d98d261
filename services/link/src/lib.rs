//! The link of one host as etna opens it — iceoryx2's own cross-host link
//! (`iceoryx2-link`'s tunnel over the zenoh carrier), forwarding only the
//! services it is allowed — shared by the `etna-link` process and by
//! `etna-link-probe`, which can hold one in its own process for the
//! benchmark's embedded variant.

use iceoryx2::prelude::*;
use iceoryx2::service::service_hash::ServiceHash;
use iceoryx2_integrations_zenoh_link_carrier::ZenohCarrier;
use iceoryx2_link::Link;
use iceoryx2_link_tunnel::Tunnel;
use std::collections::BTreeSet;

/// iceoryx2's link over the zenoh carrier, as etna opens it.
pub type ZenohLink = Link<ipc::Service, Tunnel<ZenohCarrier>>;

/// The hashes a bridge of service `name` is known by: its publish-subscribe
/// and its event service (the link bridges either).
pub fn bridge_hashes(name: &ServiceName) -> [ServiceHash; 2] {
    use iceoryx2::service::messaging_pattern::MessagingPattern;
    type Hasher = <ipc::Service as iceoryx2::service::Service>::ServiceNameHasher;
    [
        ServiceHash::new::<Hasher>(name, MessagingPattern::PublishSubscribe),
        ServiceHash::new::<Hasher>(name, MessagingPattern::Event),
    ]
}

/// Whether every service of `wanted` (see [`bridge_hashes`]) is bridged.
pub fn all_bridged(link: &ZenohLink, wanted: &[[ServiceHash; 2]]) -> bool {
    let bridges = link.bridges();
    wanted.iter().all(|h| h.iter().any(|h| bridges.contains(h)))
}

/// `endpoint` as a zenoh endpoint of etna's form (`tcp/<ip>:<port>` or
/// `udp/…`), else why not.
pub fn check_endpoint(endpoint: &str) -> Result<(), String> {
    match endpoint.split_once('/') {
        Some(("tcp" | "udp", address)) if address.parse::<std::net::SocketAddr>().is_ok() => Ok(()),
        _ => Err(format!(
            "endpoint {endpoint:?} is not `tcp/<ip>:<port>` or `udp/<ip>:<port>`"
        )),
    }
}

/// The zenoh session of the link: a peer that listens on `listen`,
/// connects to `connect`, and does not scout (the graph names its hosts).
pub fn zenoh_config(listen: &str, connect: &[String]) -> Result<zenoh::Config, String> {
    check_endpoint(listen)?;
    for c in connect {
        check_endpoint(c)?;
    }
    let json = |v: &[String]| {
        let quoted: Vec<String> = v.iter().map(|s| format!("{s:?}")).collect();
        format!("[{}]", quoted.join(","))
    };
    let mut config = zenoh::Config::default();
    for (key, value) in [
        ("mode", "\"peer\"".to_string()),
        ("listen/endpoints", json(&[listen.to_string()])),
        ("connect/endpoints", json(connect)),
        ("scouting/multicast/enabled", "false".to_string()),
        // Room for a burst of the 1 kHz streams while this process is off
        // its CPU: a full queue drops a sample after `wait_before_drop`
        // (zenoh's defaults: 2 batches, 1 ms).
        ("transport/link/tx/queue/size/data", "16".to_string()),
        (
            "transport/link/tx/queue/congestion_control/drop/wait_before_drop",
            "20000".to_string(),
        ),
    ] {
        config
            .insert_json5(key, &value)
            .map_err(|e| format!("zenoh config `{key}` = {value}: {e}"))?;
    }
    Ok(config)
}

/// `config` with etna's quality of service as its defaults: the tunnel
/// creates the mirror of a service the peers offer with the local defaults,
/// and a process of this host that then opens it asks for etna's (16
/// subscribers, 16 nodes, …), which iceoryx2's defaults (8, 20) refuse.
pub fn mirror_defaults(mut config: iceoryx2::config::Config) -> iceoryx2::config::Config {
    use etna_contracts::services::qos;
    let p = &mut config.defaults.publish_subscribe;
    p.max_subscribers = qos::MAX_SUBSCRIBERS;
    p.max_publishers = qos::MAX_PUBLISHERS;
    p.max_nodes = qos::MAX_NODES;
    p.subscriber_max_buffer_size = qos::SUBSCRIBER_BUFFER;
    p.subscriber_max_borrowed_samples = qos::MAX_BORROWED;
    p.publisher_history_size = 0;
    p.enable_safe_overflow = true;
    let e = &mut config.defaults.event;
    e.max_listeners = qos::MAX_EVENT_PORTS;
    e.max_notifiers = qos::MAX_EVENT_PORTS;
    e.max_nodes = qos::MAX_NODES;
    config
}

/// The link of host `host`: its iceoryx2 node `etna_link_<host>`, a zenoh
/// peer on `listen` connecting to `connect` (see [`zenoh_config`]), mirrors
/// with etna's QoS, and only the services named in `allowed` bridged.
pub fn open_link(
    host: &str,
    listen: &str,
    connect: &[String],
    allowed: BTreeSet<String>,
) -> Result<ZenohLink, String> {
    let config = etna_runtime::ipc::ipc_config()?;
    let name: NodeName = format!("etna_link_{host}")
        .as_str()
        .try_into()
        .map_err(|e| format!("invalid node name for host `{host}`: {e:?}"))?;
    let node = NodeBuilder::new()
        .name(&name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| format!("cannot create the link's iceoryx2 node: {e:?}"))?;
    let carrier = ZenohCarrier::create(zenoh_config(listen, connect)?)
        .map_err(|e| format!("cannot open the zenoh session on {listen}: {e:?}"))?;
    Ok(
        Link::new(node, Tunnel::new(carrier, &mirror_defaults(config)))
            .with_filter(move |s: &ServiceName| allowed.contains(s.as_str())),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_are_etna_zenoh_endpoints() {
        assert!(check_endpoint("tcp/10.23.0.1:7447").is_ok());
        assert!(check_endpoint("udp/[::1]:7447").is_ok());
        for bad in [
            "10.23.0.1:7447",
            "quic/10.0.0.1:1",
            "tcp/host:1",
            "tcp/10.0.0.1",
        ] {
            assert!(check_endpoint(bad).unwrap_err().contains(bad), "{bad}");
        }
    }
}
