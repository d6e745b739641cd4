//! Fuzz target for `sheetpiler::can::decode`: any frame gives a message or a typed error,
//! never a panic, and every message it accepts re-encodes and decodes to itself.
//!
//! Input layout: 4 bytes identifier (little-endian, masked to 29 bits), 1 byte `len` (taken
//! as is, so out-of-range lengths are exercised too), then up to 8 payload bytes.
//!
//! Run (stable toolchain): `cd fuzz && RUSTC_BOOTSTRAP=1 cargo fuzz run decode -- -max_total_time=60`
#![no_main]

use libfuzzer_sys::fuzz_target;
use sheetpiler::can::{Addresses, Frame, decode, encode};

fuzz_target!(|input: &[u8]| {
    let Some((head, rest)) = input.split_first_chunk::<5>() else {
        return;
    };
    let id = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) & 0x1FFF_FFFF;
    let mut data = [0u8; 8];
    for (d, s) in data.iter_mut().zip(rest) {
        *d = *s;
    }
    let frame = Frame {
        id,
        len: head[4],
        data,
    };
    let addrs = Addresses::default();
    if let Ok(msg) = decode(&frame, &addrs) {
        let again = encode(&msg, &addrs).expect("a decoded message must re-encode");
        assert_eq!(
            decode(&again, &addrs),
            Ok(msg),
            "re-encoded frame {again:?}"
        );
    }
});
