//! A live UDP input flooded faster than it is drained: every datagram that reached the
//! socket is delivered or counted as dropped, by the kernel (its receive buffer full,
//! `SO_RXQ_OVFL`) or by the queue behind the receive thread.

use boresight_publisher::source::{BoundUdp, UdpOptions, UdpSpec};
use std::net::UdpSocket;
use std::time::Duration;

#[test]
fn a_flooded_udp_input_counts_every_drop_and_delivered_plus_dropped_is_sent() {
    let spec = UdpSpec::parse("udp://127.0.0.1:0").expect("spec");
    // A small kernel buffer and a small queue, so both overflow.
    let bound = BoundUdp::bind(
        &spec,
        UdpOptions {
            receive_buffer_bytes: 4096,
            queue_datagrams: 16,
        },
    )
    .expect("bind");
    let to = bound.local_addr().expect("bound address");
    let sender = UdpSocket::bind("127.0.0.1:0").expect("sender");
    let payload = [0x30u8; 200];
    let mut sent = 0u64;
    // Before the receive thread runs: the kernel's buffer fills and drops the rest.
    for _ in 0..2000 {
        sender.send_to(&payload, to).expect("send");
        sent += 1;
    }
    let mut receiver = bound.start().expect("start");
    // Nothing is drained while more comes: the queue fills and drops the rest.
    for burst in 0..100 {
        for _ in 0..20 {
            sender.send_to(&payload, to).expect("send");
            sent += 1;
        }
        if burst % 10 == 0 {
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    // Let the thread take what the kernel holds, then drain the queue.
    std::thread::sleep(Duration::from_millis(300));
    let mut delivered = 0u64;
    while let Some(d) = receiver.recv(Duration::from_millis(100)).expect("recv") {
        assert_eq!(d.len(), payload.len());
        delivered += 1;
    }
    let drops = receiver.close();
    assert_eq!(drops.delivered, delivered);
    assert!(drops.by_kernel > 0, "{drops:?}");
    assert!(drops.in_queue > 0, "{drops:?}");
    assert_eq!(
        drops.delivered + drops.by_kernel + drops.in_queue,
        sent,
        "{drops:?} of {sent} sent"
    );
}
