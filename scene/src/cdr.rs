//! A CDR writer for the standard ROS 2 messages of the scene: little-endian, the encapsulation
//! header `00 01 00 00`, each primitive aligned to its size counted from the end of that header
//! (XCDR1, what rmw implementations write). Strings are a `u32` length that counts the closing
//! NUL, the bytes, the NUL; sequences a `u32` element count, then the elements.

/// Bytes of one message being written.
pub(crate) struct Writer<'a> {
    out: &'a mut Vec<u8>,
    /// Index in `out` where the payload (after the encapsulation header) starts.
    origin: usize,
}

impl<'a> Writer<'a> {
    /// Starts a message at the end of `out`.
    pub(crate) fn new(out: &'a mut Vec<u8>) -> Self {
        out.extend_from_slice(&[0, 1, 0, 0]);
        let origin = out.len();
        Writer { out, origin }
    }

    fn align(&mut self, n: usize) {
        let pos = self.out.len() - self.origin;
        let pad = (n - pos % n) % n;
        self.out.resize(self.out.len() + pad, 0);
    }

    pub(crate) fn bool(&mut self, v: bool) {
        self.out.push(v as u8);
    }
    pub(crate) fn i32(&mut self, v: i32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn u32(&mut self, v: u32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f32(&mut self, v: f32) {
        self.align(4);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn f64(&mut self, v: f64) {
        self.align(8);
        self.out.extend_from_slice(&v.to_le_bytes());
    }
    pub(crate) fn string(&mut self, s: &str) {
        // A NUL inside would end the string early for a C reader: cut it there.
        let s = s.split('\0').next().unwrap_or("");
        self.u32(s.len() as u32 + 1);
        self.out.extend_from_slice(s.as_bytes());
        self.out.push(0);
    }
    /// The element count of a sequence (the elements follow).
    pub(crate) fn len(&mut self, n: usize) {
        self.u32(n as u32);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn alignment_counts_from_the_end_of_the_encapsulation_header() {
        let mut out = Vec::new();
        let mut w = Writer::new(&mut out);
        w.bool(true);
        w.f64(1.0);
        w.string("ab");
        assert_eq!(&out[..4], &[0, 1, 0, 0]);
        // bool at 0, seven bytes of padding, the f64 at 8..16, then the string.
        assert_eq!(out[4], 1);
        assert_eq!(&out[5..12], &[0; 7]);
        assert_eq!(&out[12..20], &1.0f64.to_le_bytes());
        assert_eq!(&out[20..24], &3u32.to_le_bytes());
        assert_eq!(&out[24..], b"ab\0");
    }
}
