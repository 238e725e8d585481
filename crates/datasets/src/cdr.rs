//! A reader of the OMG CDR encoding ROS 2 uses for messages (XCDR1, plain or little/big
//! endian), with what the sensor messages need: primitives aligned to their size from the
//! start of the payload after the 4-byte encapsulation header, strings and sequences with a
//! `uint32` length first.

/// Where a message's bytes ran short or did not make sense.
pub(crate) type CdrResult<T> = std::result::Result<T, String>;

/// A cursor over one CDR message.
pub(crate) struct Cdr<'a> {
    bytes: &'a [u8],
    at: usize,
    little: bool,
}

impl<'a> Cdr<'a> {
    /// The payload of `message`, after its encapsulation header.
    pub(crate) fn new(message: &'a [u8]) -> CdrResult<Self> {
        let header = message
            .get(..4)
            .ok_or("is shorter than the 4-byte CDR encapsulation header")?;
        // CDR_BE = 0x0000, CDR_LE = 0x0001 (PL_CDR variants are not used for plain messages).
        let little = match header[..2] {
            [0, 0] => false,
            [0, 1] => true,
            _ => {
                return Err(format!(
                    "has encapsulation {:02x}{:02x}, not plain CDR (0000 or 0001)",
                    header[0], header[1]
                ));
            }
        };
        Ok(Self {
            bytes: &message[4..],
            at: 0,
            little,
        })
    }

    fn take(&mut self, n: usize, align: usize) -> CdrResult<&'a [u8]> {
        let start = self.at.next_multiple_of(align);
        let end = start
            .checked_add(n)
            .filter(|&e| e <= self.bytes.len())
            .ok_or_else(|| {
                format!(
                    "ends early: {n} bytes wanted at offset {start}, {} there",
                    self.bytes.len()
                )
            })?;
        self.at = end;
        Ok(&self.bytes[start..end])
    }

    fn array<const N: usize>(&mut self) -> CdrResult<[u8; N]> {
        let mut a: [u8; N] = self.take(N, N)?.try_into().expect("N bytes");
        if !self.little {
            a.reverse();
        }
        Ok(a)
    }

    pub(crate) fn u8(&mut self) -> CdrResult<u8> {
        Ok(self.take(1, 1)?[0])
    }

    pub(crate) fn u32(&mut self) -> CdrResult<u32> {
        self.array().map(u32::from_le_bytes)
    }

    pub(crate) fn i32(&mut self) -> CdrResult<i32> {
        self.array().map(i32::from_le_bytes)
    }

    pub(crate) fn f64(&mut self) -> CdrResult<f64> {
        self.array().map(f64::from_le_bytes)
    }

    /// A string: length with its terminating NUL, the bytes, the NUL.
    pub(crate) fn string(&mut self) -> CdrResult<String> {
        let n = self.u32()? as usize;
        let bytes = self.take(n, 1)?;
        let text = bytes.strip_suffix(&[0]).unwrap_or(bytes);
        String::from_utf8(text.to_vec()).map_err(|_| "has a string that is not UTF-8".into())
    }

    /// A `sequence<uint8>` (image data), borrowed.
    pub(crate) fn bytes(&mut self) -> CdrResult<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n, 1)
    }

    /// A `sequence<double>`.
    pub(crate) fn f64_sequence(&mut self) -> CdrResult<Vec<f64>> {
        let n = self.u32()? as usize;
        if n > self.bytes.len() / 8 {
            return Err(format!(
                "has a sequence of {n} doubles, longer than the message"
            ));
        }
        (0..n).map(|_| self.f64()).collect()
    }

    /// `double[N]`.
    pub(crate) fn f64_array<const N: usize>(&mut self) -> CdrResult<[f64; N]> {
        let mut a = [0.0; N];
        for v in &mut a {
            *v = self.f64()?;
        }
        Ok(a)
    }

    /// `std_msgs/Header`: the stamp in seconds, and the frame id.
    pub(crate) fn header(&mut self) -> CdrResult<(f64, String)> {
        let sec = self.i32()?;
        let nanosec = self.u32()?;
        let frame_id = self.string()?;
        Ok((f64::from(sec) + f64::from(nanosec) * 1e-9, frame_id))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A little-endian message: header (stamp 12 s + 5e8 ns, "cam"), a u8, a u32 after
    /// padding, a 2-byte sequence.
    fn message(little: bool) -> Vec<u8> {
        let w32 = |v: u32| {
            if little {
                v.to_le_bytes()
            } else {
                v.to_be_bytes()
            }
        };
        let mut m = vec![0, u8::from(little), 0, 0];
        m.extend(w32(12));
        m.extend(w32(500_000_000));
        m.extend(w32(4));
        m.extend(b"cam\0");
        m.push(7);
        m.extend([0, 0, 0]);
        m.extend(w32(640));
        m.extend(w32(2));
        m.extend([9, 8]);
        m
    }

    #[test]
    fn fields_are_read_aligned_in_either_byte_order() {
        for little in [true, false] {
            let bytes = message(little);
            let mut c = Cdr::new(&bytes).unwrap();
            let (stamp, frame) = c.header().unwrap();
            assert!((stamp - 12.5).abs() < 1e-12);
            assert_eq!(frame, "cam");
            assert_eq!(c.u8().unwrap(), 7);
            assert_eq!(c.u32().unwrap(), 640);
            assert_eq!(c.bytes().unwrap(), &[9, 8]);
        }
    }

    #[test]
    fn a_short_or_foreign_message_is_an_error() {
        let bytes = message(true);
        let mut c = Cdr::new(&bytes[..14]).unwrap();
        assert!(c.header().unwrap_err().contains("ends early"));
        assert!(Cdr::new(&[0, 2, 0, 0]).is_err());
        assert!(Cdr::new(&[0]).is_err());
        let mut huge = vec![0, 1, 0, 0];
        huge.extend(u32::MAX.to_le_bytes());
        assert!(Cdr::new(&huge).unwrap().f64_sequence().is_err());
    }
}
