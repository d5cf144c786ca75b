//! A minimal TFLite model writer: the one-operator model `out = op(a, b)`, for the
//! decoder's tests and as a fuzz seed that needs no downloaded model.

/// A minimal forward-laid FlatBuffer writer, enough for a one-operator TFLite model.
#[derive(Debug, Default)]
struct Fb {
    buf: Vec<u8>,
}

enum F {
    U8(u8),
    I32(i32),
    /// An offset to be patched (slot returned).
    Off,
}

impl Fb {
    fn align(&mut self, n: usize) {
        while self.buf.len() % n != 0 {
            self.buf.push(0);
        }
    }
    /// Writes a table; returns its position and the positions of its offset slots.
    fn table(&mut self, fields: &[(usize, F)]) -> (usize, Vec<usize>) {
        self.align(4);
        let n = fields.iter().map(|(i, _)| i + 1).max().unwrap_or(0);
        let vt = self.buf.len();
        let vt_len = 4 + 2 * n;
        self.buf.resize(vt + vt_len, 0);
        self.align(4);
        let table = self.buf.len();
        self.buf
            .extend_from_slice(&((table - vt) as i32).to_le_bytes());
        let mut slots = Vec::new();
        for (id, f) in fields {
            let off = self.buf.len() - table;
            self.buf[vt + 4 + 2 * id..vt + 6 + 2 * id].copy_from_slice(&(off as u16).to_le_bytes());
            match f {
                F::U8(v) => self.buf.extend_from_slice(&[*v, 0, 0, 0]),
                F::I32(v) => self.buf.extend_from_slice(&v.to_le_bytes()),
                F::Off => {
                    slots.push(self.buf.len());
                    self.buf.extend_from_slice(&[0; 4]);
                }
            }
        }
        let size = self.buf.len() - table;
        self.buf[vt..vt + 2].copy_from_slice(&(vt_len as u16).to_le_bytes());
        self.buf[vt + 2..vt + 4].copy_from_slice(&(size as u16).to_le_bytes());
        (table, slots)
    }
    fn patch(&mut self, slot: usize, target: usize) {
        self.buf[slot..slot + 4].copy_from_slice(&((target - slot) as u32).to_le_bytes());
    }
    fn ints(&mut self, slot: usize, v: &[i32]) {
        self.align(4);
        let p = self.buf.len();
        self.buf.extend_from_slice(&(v.len() as u32).to_le_bytes());
        for x in v {
            self.buf.extend_from_slice(&x.to_le_bytes());
        }
        self.patch(slot, p);
    }
    /// A vector of `n` table offsets; returns the element slots.
    fn offsets(&mut self, slot: usize, n: usize) -> Vec<usize> {
        self.align(4);
        let p = self.buf.len();
        self.buf.extend_from_slice(&(n as u32).to_le_bytes());
        let slots = (0..n).map(|i| p + 4 + 4 * i).collect();
        self.buf.resize(p + 4 + 4 * n, 0);
        self.patch(slot, p);
        slots
    }
}

/// A TFLite model `out = op(a, b)` on two `[1, 4]` float inputs, with builtin code `code`.
pub fn one_op_model(code: i32) -> Vec<u8> {
    let mut fb = Fb::default();
    fb.buf.extend_from_slice(&[0, 0, 0, 0]);
    fb.buf.extend_from_slice(b"TFL3");
    let (root, s) = fb.table(&[(0, F::I32(3)), (1, F::Off), (2, F::Off), (4, F::Off)]);
    fb.patch(0, root);
    let codes = fb.offsets(s[0], 1);
    let (oc, _) = fb.table(&[(0, F::U8(code.min(127) as u8)), (3, F::I32(code))]);
    fb.patch(codes[0], oc);
    let subs = fb.offsets(s[1], 1);
    let (sub, ss) = fb.table(&[(0, F::Off), (1, F::Off), (2, F::Off), (3, F::Off)]);
    fb.patch(subs[0], sub);
    let tensors = fb.offsets(ss[0], 3);
    for t in tensors {
        let (tt, ts) = fb.table(&[(0, F::Off), (1, F::U8(0)), (2, F::I32(0))]);
        fb.patch(t, tt);
        fb.ints(ts[0], &[1, 4]);
    }
    fb.ints(ss[1], &[0, 1]);
    fb.ints(ss[2], &[2]);
    let ops = fb.offsets(ss[3], 1);
    let (op, os) = fb.table(&[(0, F::I32(0)), (1, F::Off), (2, F::Off)]);
    fb.patch(ops[0], op);
    fb.ints(os[0], &[0, 1]);
    fb.ints(os[1], &[2]);
    let bufs = fb.offsets(s[2], 1);
    let (b, _) = fb.table(&[]);
    fb.patch(bufs[0], b);
    fb.buf
}
