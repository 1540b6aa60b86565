//! Consistent Overhead Byte Stuffing (Cheshire & Baker, 1999): a frame's bytes re-coded without
//! any 0x00, so 0x00 can delimit frames on the wire. A receiver that joins mid-stream, or after
//! garbage, is back in step at the next 0x00. Overhead: one byte per 254 bytes, plus one.

/// Encodes `data` into `out` (appended), without the trailing 0x00 delimiter.
pub fn encode(data: &[u8], out: &mut Vec<u8>) {
    let mut code_at = out.len();
    out.push(0);
    let mut code: u8 = 1;
    for &b in data {
        if b == 0 {
            out[code_at] = code;
            code_at = out.len();
            out.push(0);
            code = 1;
        } else {
            out.push(b);
            code += 1;
            if code == 0xFF {
                out[code_at] = code;
                code_at = out.len();
                out.push(0);
                code = 1;
            }
        }
    }
    out[code_at] = code;
}

/// Largest encoded length of `n` bytes of data (delimiter not included).
pub const fn max_encoded_len(n: usize) -> usize {
    n + n / 254 + 1
}

/// Decodes one COBS frame (delimiter removed) into `out` (cleared first). `None` when `frame`
/// is not valid COBS: a 0x00 inside, or a code byte pointing past the end.
pub fn decode(frame: &[u8], out: &mut Vec<u8>) -> Option<()> {
    out.clear();
    let mut i = 0;
    while i < frame.len() {
        let code = frame[i] as usize;
        if code == 0 || i + code > frame.len() {
            return None;
        }
        let block = &frame[i + 1..i + code];
        if block.contains(&0) {
            return None;
        }
        out.extend_from_slice(block);
        i += code;
        // A code below 0xFF stands for a 0x00 after its block, except at the very end.
        if code < 0xFF && i < frame.len() {
            out.push(0);
        }
    }
    Some(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn enc(d: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        encode(d, &mut v);
        v
    }

    #[test]
    fn known_vectors_from_the_paper() {
        assert_eq!(enc(&[]), [1]);
        assert_eq!(enc(&[0]), [1, 1]);
        assert_eq!(enc(&[0, 0]), [1, 1, 1]);
        assert_eq!(enc(&[0x11, 0x22, 0, 0x33]), [3, 0x11, 0x22, 2, 0x33]);
        assert_eq!(enc(&[0x11, 0x22, 0x33, 0x44]), [5, 0x11, 0x22, 0x33, 0x44]);
        let run: Vec<u8> = (1..=254).collect();
        let e = enc(&run);
        assert_eq!((e[0], e.len()), (0xFF, 256));
    }

    #[test]
    fn invalid_frames_are_refused() {
        let mut out = Vec::new();
        assert!(decode(&[5, 1, 2], &mut out).is_none(), "code past the end");
        assert!(decode(&[3, 1, 0, 2], &mut out).is_none(), "a zero inside");
        assert!(decode(&[0], &mut out).is_none());
    }

    proptest! {
        #[test]
        fn round_trips_and_never_holds_a_zero(data in proptest::collection::vec(any::<u8>(), 0..1200)) {
            let e = enc(&data);
            prop_assert!(!e.contains(&0));
            prop_assert!(e.len() <= max_encoded_len(data.len()));
            let mut out = Vec::new();
            prop_assert!(decode(&e, &mut out).is_some());
            prop_assert_eq!(out, data);
        }

        #[test]
        fn no_input_panics_the_decoder(frame in proptest::collection::vec(any::<u8>(), 0..600)) {
            let mut out = Vec::new();
            let _ = decode(&frame, &mut out);
        }
    }
}
