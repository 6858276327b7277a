//! One conformance suite over every transport backend: delivery, wildcards, late
//! topics, ordering, empty and large payloads. Each test uses its own namespace.
#![allow(clippy::unwrap_used)] // tests: a failed unwrap is a failed test

use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

use protocol::transport::{self, Publisher, Subscriber, Transport, TransportConfig, TransportKind};

static N: AtomicU32 = AtomicU32::new(0);

fn ns(tag: &str) -> String {
    format!(
        "conf-{}-{}-{tag}",
        std::process::id(),
        N.fetch_add(1, Ordering::SeqCst)
    )
}

/// Two endpoints of the same bus, as two processes would have.
fn pair(kind: TransportKind) -> (Arc<dyn Transport>, Arc<dyn Transport>) {
    if kind == TransportKind::Memory {
        let b: Arc<dyn Transport> = Arc::new(transport::MemoryBus::new());
        return (b.clone(), b);
    }
    let a = transport::open(&TransportConfig::new(
        kind,
        &format!("conf-a-{}", N.fetch_add(1, Ordering::SeqCst)),
    ))
    .unwrap();
    let b = transport::open(&TransportConfig::new(
        kind,
        &format!("conf-b-{}", N.fetch_add(1, Ordering::SeqCst)),
    ))
    .unwrap();
    (a, b)
}

/// Publishes probes until the subscriber sees one (subscriptions propagate
/// asynchronously), then drains; fails after 15 s.
fn settle(p: &mut dyn Publisher, s: &mut dyn Subscriber) {
    let t0 = Instant::now();
    loop {
        p.put(b"probe").unwrap();
        if let Some(r) = s.recv(Duration::from_millis(50)).unwrap()
            && r.payload == b"probe"
        {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(15),
            "subscription never connected"
        );
    }
    while s.recv(Duration::from_millis(100)).unwrap().is_some() {}
}

fn recv_n(s: &mut dyn Subscriber, n: usize) -> Vec<transport::Received> {
    let mut out = Vec::new();
    let t0 = Instant::now();
    while out.len() < n && t0.elapsed() < Duration::from_secs(15) {
        if let Some(r) = s.recv(Duration::from_millis(200)).unwrap() {
            out.push(r);
        }
    }
    out
}

fn delivery_in_order(kind: TransportKind) {
    let (a, b) = pair(kind);
    let topic = format!("erosion/{}/closure/response", ns("order"));
    let mut s = b.subscriber(&topic).unwrap();
    let mut p = a.publisher(&topic).unwrap();
    settle(p.as_mut(), s.as_mut());
    for i in 0u32..100 {
        p.put(&i.to_le_bytes()).unwrap();
    }
    let got = recv_n(s.as_mut(), 100);
    let vals: Vec<u32> = got
        .iter()
        .map(|r| u32::from_le_bytes(r.payload[..4].try_into().unwrap()))
        .collect();
    assert_eq!(vals, (0..100).collect::<Vec<_>>());
    assert!(got.iter().all(|r| r.topic == topic));
}

fn wildcard_sees_topics_created_later(kind: TransportKind) {
    let (a, b) = pair(kind);
    let n = ns("wild");
    let mut s = b.subscriber(&format!("erosion/{n}/**")).unwrap();
    let t1 = format!("erosion/{n}/micro/x/status");
    let mut p1 = a.publisher(&t1).unwrap();
    settle(p1.as_mut(), s.as_mut());
    let t2 = format!("erosion/{n}/micro/y/request");
    let mut p2 = a.publisher(&t2).unwrap();
    settle(p2.as_mut(), s.as_mut());
    p1.put(b"one").unwrap();
    p2.put(b"two").unwrap();
    let mut got: Vec<(String, Vec<u8>)> = recv_n(s.as_mut(), 2)
        .into_iter()
        .map(|r| (r.topic, r.payload))
        .collect();
    got.sort();
    assert_eq!(got, vec![(t1, b"one".to_vec()), (t2, b"two".to_vec())]);
    // A topic outside the pattern is not delivered.
    let mut other = a
        .publisher(&format!("erosion/{}/closure/response", ns("other")))
        .unwrap();
    other.put(b"no").unwrap();
    assert!(s.recv(Duration::from_millis(300)).unwrap().is_none());
}

fn empty_and_large_payloads(kind: TransportKind) {
    let (a, b) = pair(kind);
    let topic = format!("erosion/{}/micro/n/request", ns("sizes"));
    let mut s = b.subscriber(&topic).unwrap();
    let mut p = a.publisher(&topic).unwrap();
    settle(p.as_mut(), s.as_mut());
    let sizes = [0usize, 64, 4096, 256 << 10, 2 << 20];
    for &n in &sizes {
        let payload: Vec<u8> = (0..n).map(|i| (i % 251) as u8).collect();
        p.put(&payload).unwrap();
        let got = recv_n(s.as_mut(), 1);
        assert_eq!(got.len(), 1, "{n}-byte payload not delivered");
        assert_eq!(got[0].payload, payload, "{n}-byte payload corrupted");
    }
}

/// A subscriber that never reads must not stall its publishers: they wait a bounded
/// time for its buffer, then drop what it cannot take (and keep delivering to others).
fn idle_subscriber_does_not_stall_publishers(kind: TransportKind) {
    let (a, b) = pair(kind);
    let topic = format!("erosion/{}/macro/r/status", ns("stall"));
    let mut reader = b.subscriber(&topic).unwrap();
    let _idle = b.subscriber(&topic).unwrap();
    let mut p = a.publisher(&topic).unwrap();
    settle(p.as_mut(), reader.as_mut());
    let t0 = Instant::now();
    let mut got = 0;
    for i in 0u32..2000 {
        p.put(&i.to_le_bytes()).unwrap();
        while reader.recv(Duration::ZERO).unwrap().is_some() {
            got += 1;
        }
    }
    got += recv_n(reader.as_mut(), 2000 - got).len();
    assert_eq!(got, 2000, "the reading subscriber gets everything");
    // Bound: one max_block (20 ms) wait per second per stuck subscriber; 2000 waits would be 40 s.
    assert!(
        t0.elapsed() < Duration::from_secs(5),
        "publisher stalled for {:?}",
        t0.elapsed()
    );
}

macro_rules! suite {
    ($m:ident, $kind:expr) => {
        mod $m {
            #[test]
            fn delivery_in_order() {
                super::delivery_in_order($kind)
            }
            #[test]
            fn wildcard_sees_topics_created_later() {
                super::wildcard_sees_topics_created_later($kind)
            }
            #[test]
            fn empty_and_large_payloads() {
                super::empty_and_large_payloads($kind)
            }
            #[test]
            fn idle_subscriber_does_not_stall_publishers() {
                super::idle_subscriber_does_not_stall_publishers($kind)
            }
        }
    };
}

suite!(memory, protocol::transport::TransportKind::Memory);
suite!(iceoryx2, protocol::transport::TransportKind::Iceoryx2);
suite!(zenoh, protocol::transport::TransportKind::Zenoh);

/// iceoryx2: a subscriber that appears after messages were sent (a recorder discovering
/// a new topic) still receives them, from the service history.
#[test]
fn iceoryx2_late_subscriber_gets_history() {
    let (a, b) = pair(TransportKind::Iceoryx2);
    let topic = format!("erosion/{}/micro/n/request", ns("late"));
    let mut p = a.publisher(&topic).unwrap();
    for i in 0u32..5 {
        p.put(&i.to_le_bytes()).unwrap();
    }
    let mut s = b
        .subscriber(&format!("erosion/{}/**", topic.split('/').nth(1).unwrap()))
        .unwrap();
    let got: Vec<u32> = recv_n(s.as_mut(), 5)
        .iter()
        .map(|r| u32::from_le_bytes(r.payload[..4].try_into().unwrap()))
        .collect();
    assert_eq!(got, vec![0, 1, 2, 3, 4]);
}
