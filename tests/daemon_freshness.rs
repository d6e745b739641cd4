//! Freshness by the receive time, not the read time: frames that reached the host within
//! their period but were read late count as fresh; a sensor that stopped counts as silent
//! from its last frame's receive time, however late the daemon reads its queue. The
//! in-memory bus stamps each frame when it is sent (SocketCAN: the kernel's timestamp).
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

mod daemon_common;

use std::time::Duration;

use daemon_common::{PERIOD_US, Rig};
use sheetpiler::bus::memory::{MemoryBus, MemoryEndpoint};
use sheetpiler::bus::{Bus, Received};
use sheetpiler::core::fault::Fault;
use tokio::time::Instant;

/// Everything already received, with its receive time, without waiting.
async fn drain(endpoint: &mut MemoryEndpoint, rig: &mut Rig, start: Instant) -> usize {
    let mut n = 0;
    while let Ok(Ok(stamped)) = tokio::time::timeout(Duration::ZERO, endpoint.recv_stamped()).await
    {
        if let Received::Frame(frame) = stamped.received {
            let at_us = u64::try_from(stamped.at.duration_since(start).as_micros()).unwrap();
            rig.node.on_frame(&frame, at_us);
            n += 1;
        }
    }
    n
}

fn now_us(start: Instant) -> u64 {
    u64::try_from(Instant::now().duration_since(start).as_micros()).unwrap()
}

#[tokio::test(start_paused = true)]
async fn frames_read_late_count_from_when_they_were_received() {
    let bus = MemoryBus::new();
    let sensors = bus.endpoint();
    let mut daemon = bus.endpoint();
    let mut rig = Rig::new();
    let start = Instant::now();
    let period = Duration::from_micros(PERIOD_US);

    // 20 ordinary periods: frames, read at once, a cycle.
    for _ in 0..20 {
        tokio::time::sleep(period).await;
        for f in rig.machine.frames() {
            sensors.send_now(&f);
        }
        drain(&mut daemon, &mut rig, start).await;
        let r = rig.node.cycle(now_us(start), 0);
        assert!(r.supervisor.faults.is_empty(), "{:?}", r.supervisor.faults);
    }

    // The daemon is held up for 35 ms (a flood, a page fault ...) while the sensors go on
    // every 10 ms; the boom inclinometer (index 0) has stopped 25 ms before the read.
    let mut pressure_frames = 0;
    for k in 0..3 {
        tokio::time::sleep(period).await;
        if k == 1 {
            rig.machine.silent = Some(0);
        }
        for f in rig.machine.frames() {
            pressure_frames += usize::from(matches!(
                sheetpiler::can::decode(&f, &rig.machine.addrs),
                Ok(sheetpiler::can::Message::CylinderPressures(_))
            ));
            sensors.send_now(&f);
        }
    }
    // The pressure module sends every 20 ms: one or two of the three periods.
    assert!((1..=2).contains(&pressure_frames), "{pressure_frames}");
    tokio::time::sleep(Duration::from_millis(5)).await;
    let read = drain(&mut daemon, &mut rig, start).await;
    assert_eq!(
        read,
        3 * 8 - 2 + pressure_frames,
        "all queued frames, but the two boom inclinometer frames"
    );
    // The last boom inclinometer frame was received 25 ms ago: within its 30 ms timeout, so
    // no timeout; every other sensor 5 ms ago.
    let r = rig.node.cycle(now_us(start), 0);
    assert!(r.supervisor.faults.is_empty(), "{:?}", r.supervisor.faults);

    // 10 ms later nothing new from the boom inclinometer: 35 ms since it was received, a
    // timeout, although its last frame was read only 10 ms ago.
    tokio::time::sleep(period).await;
    for f in rig.machine.frames() {
        sensors.send_now(&f);
    }
    drain(&mut daemon, &mut rig, start).await;
    let r = rig.node.cycle(now_us(start), 0);
    assert!(
        r.supervisor.faults.contains(Fault::BoomInclinometerTimeout),
        "{:?}",
        r.supervisor.faults
    );
    assert_eq!(r.supervisor.faults.len(), 1, "{:?}", r.supervisor.faults);
}
