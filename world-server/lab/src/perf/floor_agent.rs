//! The agent of the bare floor ([`super::floor`]): `world-server floor-agent`, a hidden
//! subcommand. It opens the floor's two services, says hello, then answers every round at
//! once until the stop round, or exits when its server is gone.

use super::floor::{
    ANSWER_SERVICE, FloorId, HELLO, ROUND_SERVICE, Round, STOP, node, service_name,
};
use std::time::Duration;

/// How long a quiet agent waits before it checks that its server still lives.
const QUIET: Duration = Duration::from_millis(500);

fn fail<E: std::fmt::Debug>(what: &'static str) -> impl FnOnce(E) -> String {
    move |e| format!("floor agent {what}: {e:?}")
}

/// `world-server floor-agent --floor ID --agents N --index I`: exit 0 after the stop round.
pub fn main(floor: &str, agents: usize, index: usize) -> Result<u8, String> {
    run(&FloorId::parse(floor)?, agents, index).map(|()| 0)
}

/// Runs floor agent `index` of `agents` in floor `id` until the stop round.
pub fn run(id: &FloorId, agents: usize, index: usize) -> Result<(), String> {
    let node = node(id, agents)?;
    let round = service_name(ROUND_SERVICE);
    let answer = service_name(ANSWER_SERVICE);
    let rounds = node
        .service_builder(&round)
        .publish_subscribe::<Round>()
        .open()
        .map_err(fail("round service"))?
        .subscriber_builder()
        .create()
        .map_err(fail("subscriber"))?;
    let rung = node
        .service_builder(&round)
        .event()
        .open()
        .map_err(fail("round event"))?
        .listener_builder()
        .create()
        .map_err(fail("listener"))?;
    let answers = node
        .service_builder(&answer)
        .publish_subscribe::<Round>()
        .open()
        .map_err(fail("answer service"))?
        .publisher_builder()
        .create()
        .map_err(fail("publisher"))?;
    let ring = node
        .service_builder(&answer)
        .event()
        .open()
        .map_err(fail("answer event"))?
        .notifier_builder()
        .create()
        .map_err(fail("notifier"))?;
    let me = index as u64;
    let parent = std::os::unix::process::parent_id();
    let reply = |seq: u64| -> Result<(), String> {
        answers
            .send_copy(Round { seq, agent: me })
            .map_err(fail("send"))?;
        ring.notify().map_err(fail("notify"))?;
        Ok(())
    };
    reply(HELLO)?;
    loop {
        let mut woken = false;
        rung.timed_wait(|_| woken = true, QUIET)
            .map_err(fail("wait"))?;
        if !woken && std::os::unix::process::parent_id() != parent {
            return Err("floor agent: the floor's server is gone".into());
        }
        while let Some(s) = rounds.receive().map_err(fail("receive"))? {
            if s.seq == STOP {
                return Ok(());
            }
            reply(s.seq)?;
        }
    }
}
