//! `trajectory_digest`: FNV-1a (64-bit) over the exact bits of every robot's position at
//! every tick, in robot order. Equal digests mean equal trajectories, bit for bit.

use shared_types::Point2;

const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const PRIME: u64 = 0x0000_0100_0000_01b3;

#[derive(Debug, Clone)]
pub struct Digest(u64);

impl Default for Digest {
    fn default() -> Self {
        Self(OFFSET)
    }
}

impl Digest {
    pub fn add_positions(&mut self, positions: &[Point2]) {
        let mut h = self.0;
        for p in positions {
            for v in [p.x, p.y] {
                for b in v.to_bits().to_le_bytes() {
                    h ^= b as u64;
                    h = h.wrapping_mul(PRIME);
                }
            }
        }
        self.0 = h;
    }

    /// `fnv1a64:` and 16 hex digits.
    pub fn hex(&self) -> String {
        format!("fnv1a64:{:016x}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_vector_and_sensitivity() {
        // FNV-1a 64 of no bytes is the offset basis.
        assert_eq!(Digest::default().hex(), "fnv1a64:cbf29ce484222325");
        let mut a = Digest::default();
        a.add_positions(&[Point2::new(1.0, 2.0)]);
        let mut b = Digest::default();
        b.add_positions(&[Point2::new(1.0, f64::from_bits(2f64.to_bits() + 1))]);
        assert_ne!(a.hex(), b.hex(), "one ulp changes the digest");
    }
}
