//! One robot's link in one direction when messages can be late by varying amounts or lost:
//! every tick one message is sent with its own arrival tick (or none, when lost), and the
//! receiver holds the message it last accepted under the reordering rule.

use crate::scenario::Reorder;

#[derive(Debug, Clone, Copy)]
struct InFlight<T> {
    sent: u64,
    /// `None`: lost.
    arrives: Option<u64>,
    msg: T,
}

/// What the receiver holds after a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Received<T> {
    pub msg: T,
    /// The tick it was sent.
    pub sent: u64,
    /// It was accepted this tick.
    pub fresh: bool,
}

#[derive(Debug, Clone)]
pub struct Channel<T> {
    /// Ring of the last `depth` messages, `ring[sent % depth]`.
    ring: Vec<Option<InFlight<T>>>,
    held: Option<(u64, T)>,
    reorder: Reorder,
}

impl<T: Copy> Channel<T> {
    /// `max_delay`: the longest delay a message may be given.
    pub fn new(max_delay: u64, reorder: Reorder) -> Self {
        Self {
            ring: vec![None; max_delay as usize + 1],
            held: None,
            reorder,
        }
    }

    /// Sends `msg` at `tick` with `delay` (at most `max_delay`; `None`: lost), then accepts
    /// what arrives at `tick`: the newest-sent of the arrivals, and under `drop-stale` only if
    /// it is newer than what is held. `None` until a first message arrives.
    pub fn step(&mut self, tick: u64, msg: T, delay: Option<u64>) -> Option<Received<T>> {
        let depth = self.ring.len() as u64;
        debug_assert!(delay.is_none_or(|d| d < depth));
        self.ring[(tick % depth) as usize] = Some(InFlight {
            sent: tick,
            arrives: delay.map(|d| tick + d),
            msg,
        });
        let newest = self
            .ring
            .iter()
            .flatten()
            .filter(|m| m.arrives == Some(tick))
            .max_by_key(|m| m.sent);
        let mut fresh = false;
        if let Some(m) = newest {
            let accept = match (self.reorder, self.held) {
                (Reorder::DropStale, Some((sent, _))) => m.sent > sent,
                _ => true,
            };
            if accept {
                self.held = Some((m.sent, m.msg));
                fresh = true;
            }
        }
        self.held.map(|(sent, msg)| Received { msg, sent, fresh })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_delay_is_a_delay_line() {
        let mut c = Channel::new(3, Reorder::DropStale);
        for t in 0..10u64 {
            let r = c.step(t, t, Some(3));
            if t < 3 {
                assert_eq!(r, None);
            } else {
                assert_eq!(
                    r,
                    Some(Received {
                        msg: t - 3,
                        sent: t - 3,
                        fresh: true
                    })
                );
            }
        }
    }

    #[test]
    fn an_overtaken_message_is_dropped_or_delivered() {
        // Sent at 0 with delay 3 (arrives 3), sent at 1 with delay 1 (arrives 2).
        for (rule, at3) in [
            (Reorder::DropStale, (1, false)),
            (Reorder::Deliver, (0, true)),
        ] {
            let mut c = Channel::new(3, rule);
            assert_eq!(c.step(0, 0, Some(3)), None);
            assert_eq!(c.step(1, 1, Some(1)), None);
            assert_eq!(
                c.step(2, 2, None).map(|r| (r.msg, r.fresh)),
                Some((1, true))
            );
            assert_eq!(
                c.step(3, 3, None).map(|r| (r.msg, r.fresh)),
                Some(at3),
                "{rule}"
            );
        }
    }

    #[test]
    fn a_lost_message_never_arrives() {
        let mut c = Channel::new(0, Reorder::DropStale);
        assert_eq!(c.step(0, 7, Some(0)).map(|r| r.fresh), Some(true));
        assert_eq!(
            c.step(1, 8, None),
            Some(Received {
                msg: 7,
                sent: 0,
                fresh: false
            })
        );
    }
}
