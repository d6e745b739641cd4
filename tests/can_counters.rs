//! Rolling counters across frames: a receiver counts exactly the frames a sender's stream
//! lost, as long as no more than `window − 1` are lost in a row, and flags a frozen counter.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::indexing_slicing,
    clippy::panic
)]

use proptest::prelude::*;
use sheetpiler::can::{
    Addresses, CounterError, Cylinder, Message, RxCounter, Stroke, StrokeStatus, TxCounter, decode,
    encode,
};

fn stroke_frame(counter: u8) -> sheetpiler::can::Frame {
    let s = Stroke {
        position_mm: 100.0,
        speed_mm_per_s: 0.0,
        status: StrokeStatus::Ok,
        error_code: 0,
        counter,
    };
    encode(&Message::Stroke(Cylinder::Tilt, s), &Addresses::default()).unwrap()
}

fn received_counter(frame: &sheetpiler::can::Frame) -> u8 {
    match decode(frame, &Addresses::default()).unwrap() {
        Message::Stroke(_, s) => s.counter,
        other => panic!("not a stroke: {other:?}"),
    }
}

proptest! {
    #[test]
    fn lost_frames_are_counted_exactly(
        window in 1u8..=8,
        start in 0u8..16,
        drops in proptest::collection::vec(0u8..8, 1..200),
    ) {
        let mut tx = TxCounter::starting_at(start);
        let mut rx = RxCounter::new(window);
        let mut lost_sent = 0u32;
        let mut lost_seen = 0u32;
        rx.accept(received_counter(&stroke_frame(tx.next()))).unwrap();
        for d in drops {
            // Drop at most window - 1 frames in a row so every step stays in the window.
            let d = d % window;
            for _ in 0..d {
                let _ = tx.next();
            }
            lost_sent += u32::from(d);
            let step = rx.accept(received_counter(&stroke_frame(tx.next()))).unwrap();
            lost_seen += u32::from(step.lost_frames());
        }
        prop_assert_eq!(lost_seen, lost_sent);
    }

    #[test]
    fn a_frozen_counter_is_repeated_every_time(counter in 0u8..16, repeats in 1usize..20) {
        let mut rx = RxCounter::default();
        rx.accept(counter).unwrap();
        for _ in 0..repeats {
            let got = rx.accept(received_counter(&stroke_frame(counter)));
            prop_assert_eq!(got, Err(CounterError::Repeated { counter }));
        }
    }
}
