//! Events from topics: the `std_msgs/Bool` topics `<namespace>/active/<path>` (DENMPC's
//! style: `true` adds, `false` removes) and the text commands of the `std_msgs/String` topic
//! `<namespace>/event`, turned into [`Request`]s for the control loop.
//!
//! Text commands:
//!
//! | command | does |
//! | --- | --- |
//! | `add <path>` | applies the events of the [`Joinable`](crate::robot::Joinable) `path` |
//! | `remove <name>` | removes the component `name` (an agent with its constraints and couplings) |
//! | `set <name> <parameter> <value>...` | sets a parameter, e.g. `set uav1 weight_u 2 2 2 1` |
//!
//! `add` of a path that is not joinable is refused here and reported; a `remove` or `set` the
//! composition refuses (no such component, wrong length) is refused and reported by the
//! control loop.

use std::sync::mpsc;

use denmpc::event::Event;

use crate::robot::Roster;

/// What the control loop is asked to do at its next event phase.
#[derive(Debug)]
pub enum Request {
    /// Apply one event.
    Event(Event),
    /// Apply the events of joinable `k` (in [`Roster::joinable`] order).
    Join(usize),
}

impl From<Event> for Request {
    fn from(e: Event) -> Self {
        Self::Event(e)
    }
}

/// A thread-safe queue of requests to the control loop ([`requests`]).
#[derive(Clone, Debug)]
pub struct RequestSender(mpsc::Sender<Request>);

impl RequestSender {
    /// Queues a request; hands it back if the control loop is gone.
    pub fn send(&self, r: impl Into<Request>) -> Result<(), Request> {
        self.0.send(r.into()).map_err(|e| e.0)
    }
}

/// The control loop's end of the queue. Like [`denmpc::event::EventReceiver`] it is a
/// `std::sync::mpsc` receiver: polling an empty queue neither locks nor allocates.
#[derive(Debug)]
pub struct RequestReceiver(mpsc::Receiver<Request>);

impl RequestReceiver {
    /// The next request, if any; never blocks.
    pub fn try_next(&self) -> Option<Request> {
        self.0.try_recv().ok()
    }
}

/// A request queue.
pub fn requests() -> (RequestSender, RequestReceiver) {
    let (tx, rx) = mpsc::channel();
    (RequestSender(tx), RequestReceiver(rx))
}

/// The request of a Bool topic of joinable `k`: `true` joins, `false` removes it.
pub fn bool_request(roster: &Roster, k: usize, value: bool) -> Request {
    if value {
        Request::Join(k)
    } else {
        Request::Event(Event::Remove {
            target: roster.joinable[k].clone().into(),
        })
    }
}

/// Parses a text command (see the [module documentation](self)); the error says why it was
/// refused.
pub fn parse_command(roster: &Roster, text: &str) -> Result<Request, String> {
    let mut words = text.split_whitespace();
    let verb = words.next().ok_or("empty command")?;
    let name = words
        .next()
        .ok_or_else(|| format!("`{verb}` needs a component path"))?
        .trim_matches('/');
    let rest: Vec<&str> = words.collect();
    match verb {
        "add" | "remove" if !rest.is_empty() => Err(format!("`{verb} {name}` takes nothing more")),
        "add" => roster
            .joinable
            .iter()
            .position(|p| p == name)
            .map(Request::Join)
            .ok_or_else(|| {
                let known = if roster.joinable.is_empty() {
                    "none".to_owned()
                } else {
                    roster.joinable.join(", ")
                };
                format!("unknown component `{name}` (joinable: {known})")
            }),
        "remove" => Ok(Request::Event(Event::Remove {
            target: name.into(),
        })),
        "set" => {
            let (param, values) = rest
                .split_first()
                .ok_or("`set` needs a parameter name and values")?;
            let values = values
                .iter()
                .map(|v| {
                    v.parse::<f64>()
                        .map_err(|_| format!("`{v}` is not a number"))
                })
                .collect::<Result<Vec<f64>, String>>()?;
            if values.is_empty() {
                return Err(format!("`set {name} {param}` needs values"));
            }
            Ok(Request::Event(Event::SetParam {
                target: name.into(),
                name: (*param).to_owned(),
                values,
            }))
        }
        _ => Err(format!("unknown command `{verb}` (add, remove, set)")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use denmpc::ComponentRef;

    fn roster() -> Roster {
        Roster {
            robots: vec!["uav1".into(), "uav2".into(), "uav3".into()],
            joinable: vec!["uav3".into(), "collision_avoidance/uav1/uav3".into()],
        }
    }

    #[test]
    fn commands_become_requests_or_reasons() {
        let r = roster();
        assert!(matches!(
            parse_command(&r, "add uav3"),
            Ok(Request::Join(0))
        ));
        assert!(matches!(
            parse_command(&r, "add /collision_avoidance/uav1/uav3"),
            Ok(Request::Join(1))
        ));
        match parse_command(&r, "remove uav2").unwrap() {
            Request::Event(Event::Remove { target }) => {
                assert_eq!(target, ComponentRef::from("uav2"))
            }
            e => panic!("{e:?}"),
        }
        match parse_command(&r, "set uav1 weight_u 2 2 2 1").unwrap() {
            Request::Event(Event::SetParam { name, values, .. }) => {
                assert_eq!(
                    (name.as_str(), values),
                    ("weight_u", vec![2.0, 2.0, 2.0, 1.0])
                )
            }
            e => panic!("{e:?}"),
        }
        for (cmd, why) in [
            ("add ghost", "unknown component `ghost` (joinable: uav3, "),
            ("fly uav1", "unknown command"),
            ("set uav1 weight_u", "needs values"),
            ("set uav1 weight_u x", "not a number"),
            ("add uav1 extra", "takes nothing more"),
            ("remove", "needs a component path"),
            ("", "empty"),
        ] {
            let e = parse_command(&r, cmd).unwrap_err();
            assert!(e.contains(why), "{cmd}: {e}");
        }
        assert!(matches!(bool_request(&r, 0, true), Request::Join(0)));
        match bool_request(&r, 1, false) {
            Request::Event(Event::Remove { target }) => {
                assert_eq!(target, ComponentRef::from("collision_avoidance/uav1/uav3"))
            }
            e => panic!("{e:?}"),
        }
    }
}
