//! One set of mode colours for the 3D view, the mode timeline and README.
//!
//! The State Transitions panel of Lichtblick 1.10 (and Foxglove's panel of the same Cruise
//! origin) has no per-value colour setting: it colours a segment by its value, a string
//! through the npm `string-hash` function, modulo its palette of [`TIMELINE`]'s 28 colours
//! (`expandedLineColors`: seven base colours and their tetrad rotations). So the 3D view takes
//! its mode colours from that palette ([`mode_rgb`]), and `/robots/state` carries each mode's
//! name padded with trailing blanks chosen so that its hash lands on that same colour
//! ([`timeline_label`]). The label still reads as the mode's name; only its colour is chosen.

use shared_types::Mode;
use std::sync::OnceLock;

/// Lichtblick's timeline palette (`expandedLineColors` of `util/plotColors.ts`), in order.
pub const TIMELINE: [[u8; 3]; 28] = [
    [78, 152, 226],
    [245, 119, 77],
    [247, 223, 113],
    [92, 214, 169],
    [97, 203, 255],
    [163, 149, 226],
    [202, 214, 96],
    [226, 78, 226],
    [119, 245, 77],
    [113, 247, 156],
    [108, 92, 214],
    [228, 97, 255],
    [226, 149, 174],
    [96, 214, 167],
    [226, 152, 78],
    [77, 203, 245],
    [113, 137, 247],
    [214, 92, 137],
    [255, 149, 97],
    [212, 226, 149],
    [108, 96, 214],
    [78, 226, 78],
    [203, 77, 245],
    [247, 113, 204],
    [198, 214, 92],
    [124, 255, 97],
    [149, 226, 202],
    [214, 96, 143],
];

/// The palette slot of each mode, and the colour name README gives it.
pub const fn slot(mode: Mode) -> (usize, &'static str) {
    match mode {
        Mode::GoToGoal => (21, "green"),
        Mode::AvoidObstacle => (1, "orange"),
        Mode::AvoidRobot => (0, "blue"),
        Mode::AvoidObstacleRobot => (10, "purple"),
        Mode::FollowWall => (2, "yellow"),
        Mode::FollowWallAvoidRobot => (14, "light brown"),
        Mode::Missed => (4, "cyan"),
        Mode::BarrierStop => (17, "raspberry"),
    }
}

/// A mode's colour, 0-255.
pub fn mode_rgb(mode: Mode) -> [u8; 3] {
    TIMELINE[slot(mode).0]
}

/// npm `string-hash` over UTF-16 code units, as the timeline colours strings: from the last
/// unit to the first, `h = (h * 33) ^ unit` in 32-bit integers, starting at 5381.
pub fn string_hash(s: &str) -> u32 {
    let units: Vec<u16> = s.encode_utf16().collect();
    units
        .iter()
        .rev()
        .fold(5381i32, |h, &u| h.wrapping_mul(33) ^ i32::from(u)) as u32
}

/// The timeline slot a string gets.
pub fn timeline_slot(s: &str) -> usize {
    string_hash(s) as usize % TIMELINE.len()
}

/// Blanks that pad a label, all drawn as nothing at the end of a line: a space, a thin
/// space, a hair space and an em space. Their UTF-16 units differ in the two low bits,
/// which the hash's `* 33` never changes, so padding reaches all 28 slots (28 = 4 x 7).
const PADS: [char; 4] = [' ', '\u{2009}', '\u{200a}', '\u{2003}'];
/// Longest padding tried: 4^5 strings of that length, enough for every slot.
const MAX_PAD: u32 = 5;

/// The mode's name, padded with trailing blanks so the timeline draws it in [`mode_rgb`].
pub fn timeline_label(mode: Mode) -> &'static str {
    static LABELS: OnceLock<Vec<String>> = OnceLock::new();
    let labels = LABELS.get_or_init(|| Mode::ALL.iter().map(|&m| padded(m)).collect());
    let at = Mode::ALL.iter().position(|&m| m == mode).unwrap_or(0);
    &labels[at]
}

fn padded(mode: Mode) -> String {
    let want = slot(mode).0;
    for len in 0..=MAX_PAD {
        for digits in 0..4u32.pow(len) {
            let mut s = mode.name().to_string();
            s.extend((0..len).map(|k| PADS[(digits / 4u32.pow(k) % 4) as usize]));
            if timeline_slot(&s) == want {
                return s;
            }
        }
    }
    mode.name().to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn string_hash_is_npms() {
        // Values of `require("string-hash")(s)` in node.
        assert_eq!(string_hash(""), 5381);
        assert_eq!(string_hash("a"), 177_604);
        assert_eq!(string_hash("go-to-goal"), 1_807_437_683);
        assert_eq!(string_hash("avoid-robot\u{2009} "), 1_314_852_432);
        assert_eq!(string_hash("missed\u{2003}\u{200a}"), 2_895_839_753);
    }

    #[test]
    fn every_mode_label_reads_as_its_name_and_lands_on_its_colour() {
        for m in Mode::ALL {
            let label = timeline_label(m);
            assert_eq!(label.trim_end_matches(PADS), m.name(), "{m:?}");
            assert_eq!(timeline_slot(label), slot(m).0, "{m:?}");
        }
    }

    #[test]
    fn modes_have_distinct_colours() {
        let mut slots: Vec<usize> = Mode::ALL.iter().map(|&m| slot(m).0).collect();
        slots.sort_unstable();
        slots.dedup();
        assert_eq!(slots.len(), Mode::ALL.len());
    }

    /// README's legend names every mode with its colour's hex, and they are these.
    #[test]
    fn readme_gives_every_mode_its_colour() {
        let readme =
            std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
        let at = readme
            .find("Mode colours, the same in the 3D view")
            .expect("legend");
        let legend: String = readme[at..]
            .chars()
            .take(700)
            .collect::<String>()
            .replace('\n', " ");
        for m in Mode::ALL {
            let [r, g, b] = mode_rgb(m);
            let want = format!("{} {} (`#{r:02x}{g:02x}{b:02x}`)", m.name(), slot(m).1);
            assert!(
                legend.contains(&want),
                "README's legend lacks {want:?}: {legend}"
            );
        }
    }
}
