//! The plain CAN frame shared by the codec and the bus adapters.

/// Largest 29-bit identifier.
pub const EXTENDED_ID_MAX: u32 = 0x1FFF_FFFF;

/// One classic CAN data frame with a 29-bit (extended) identifier.
///
/// Every frame of the sheetpiler bus is a J1939 extended frame; the bus adapters drop
/// standard, remote and error frames before they reach this type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Frame {
    /// 29-bit identifier (priority, PGN, source address for J1939).
    pub id: u32,
    /// Number of valid payload bytes, 0..=8.
    pub len: u8,
    /// Payload; bytes at and beyond `len` are zero.
    pub data: [u8; 8],
}

/// Why a [`Frame`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// The identifier does not fit in 29 bits.
    #[error("identifier {id:#X} does not fit in 29 bits")]
    IdTooLarge {
        /// The rejected identifier.
        id: u32,
    },
    /// More than 8 payload bytes.
    #[error("payload of {len} bytes exceeds the 8 bytes of a classic CAN frame")]
    PayloadTooLong {
        /// The rejected payload length.
        len: usize,
    },
}

impl Frame {
    /// A frame with identifier `id` and payload `payload` (at most 8 bytes).
    pub fn new(id: u32, payload: &[u8]) -> Result<Frame, FrameError> {
        if id > EXTENDED_ID_MAX {
            return Err(FrameError::IdTooLarge { id });
        }
        let len = u8::try_from(payload.len())
            .ok()
            .filter(|&l| l <= 8)
            .ok_or(FrameError::PayloadTooLong { len: payload.len() })?;
        let mut data = [0u8; 8];
        for (d, p) in data.iter_mut().zip(payload) {
            *d = *p;
        }
        Ok(Frame { id, len, data })
    }

    /// The valid payload bytes (`len` of them; all 8 if `len` was set out of range by hand).
    pub fn payload(&self) -> &[u8] {
        self.data.get(..usize::from(self.len)).unwrap_or(&self.data)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn new_copies_payload_and_zero_fills() {
        let f = Frame::new(0x18FF_30A0, &[1, 2, 3]).unwrap();
        assert_eq!(f.len, 3);
        assert_eq!(f.payload(), &[1, 2, 3]);
        assert_eq!(f.data, [1, 2, 3, 0, 0, 0, 0, 0]);
    }

    #[test]
    fn new_rejects_long_payload_and_large_id() {
        assert_eq!(
            Frame::new(1, &[0; 9]),
            Err(FrameError::PayloadTooLong { len: 9 })
        );
        assert_eq!(
            Frame::new(0x2000_0000, &[]),
            Err(FrameError::IdTooLarge { id: 0x2000_0000 })
        );
        assert!(Frame::new(EXTENDED_ID_MAX, &[0; 8]).is_ok());
    }

    #[test]
    fn payload_of_hand_made_frame_with_bad_len_is_bounded() {
        let f = Frame {
            id: 0,
            len: 200,
            data: [7; 8],
        };
        assert_eq!(f.payload().len(), 8);
    }
}
