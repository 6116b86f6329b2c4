//! Events (thesis §7.4): structural and parameter changes applied to a
//! [`Composition`] at the start of a control update, and their two sources, a thread-safe
//! queue ([`channel`]) and a time-triggered list ([`TimedEvents`]).
//!
//! A structural event (add, remove) yields a [`LayoutMap`] from the old to the new layout, by
//! which the solver carries the staying components' solution over (warm start); a parameter
//! event changes no layout. An invalid event returns a [`ComposeError`] and leaves the
//! composition unchanged. Events may allocate; an update without events must not, so both
//! sources are polled without allocating or locking when nothing is pending.
//!
//! Events can address components by handle or by the user-chosen name given when they were
//! added ([`AddOptions::name`]), resolved when the event is applied: an event list prepared in
//! advance can add agent `"uav3"` and then a coupling to `"uav3"`.

use std::fmt;
use std::sync::mpsc;

use crate::component::Component;
use crate::compose::{
    AddOptions, ComposeError, Composition, Handle, LayoutMap, LayoutSnapshot, Retired,
};

/// A component named by handle or by its user-chosen name.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum ComponentRef {
    /// By handle.
    Handle(Handle),
    /// By the name given in [`AddOptions::name`].
    Name(String),
}

impl From<Handle> for ComponentRef {
    fn from(h: Handle) -> Self {
        Self::Handle(h)
    }
}

impl From<&str> for ComponentRef {
    fn from(n: &str) -> Self {
        Self::Name(n.to_owned())
    }
}

impl From<String> for ComponentRef {
    fn from(n: String) -> Self {
        Self::Name(n)
    }
}

/// A change of the composed problem.
pub enum Event {
    /// Add an agent.
    AddAgent {
        /// The agent.
        component: Box<dyn Component>,
        /// Name and parameter override.
        options: AddOptions,
    },
    /// Add a constraint on one agent.
    AddConstraint {
        /// The constraint.
        component: Box<dyn Component>,
        /// The agent it constrains.
        agent: ComponentRef,
        /// Name and parameter override.
        options: AddOptions,
    },
    /// Add a coupling over the ordered pair `(i, j)`.
    AddCoupling {
        /// The coupling.
        component: Box<dyn Component>,
        /// Agent bound to side `i`.
        i: ComponentRef,
        /// Agent bound to side `j`.
        j: ComponentRef,
        /// Name and parameter override.
        options: AddOptions,
    },
    /// Remove a component (an agent with its constraints and couplings).
    Remove {
        /// The component.
        target: ComponentRef,
    },
    /// Set one named parameter of a component.
    SetParam {
        /// The component.
        target: ComponentRef,
        /// Parameter name.
        name: String,
        /// New values (the parameter's length).
        values: Vec<f64>,
    },
}

impl fmt::Debug for Event {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::AddAgent { component, options } => f
                .debug_struct("AddAgent")
                .field("component", &component.info().name)
                .field("options", options)
                .finish(),
            Self::AddConstraint {
                component,
                agent,
                options,
            } => f
                .debug_struct("AddConstraint")
                .field("component", &component.info().name)
                .field("agent", agent)
                .field("options", options)
                .finish(),
            Self::AddCoupling {
                component,
                i,
                j,
                options,
            } => f
                .debug_struct("AddCoupling")
                .field("component", &component.info().name)
                .field("i", i)
                .field("j", j)
                .field("options", options)
                .finish(),
            Self::Remove { target } => f.debug_struct("Remove").field("target", target).finish(),
            Self::SetParam {
                target,
                name,
                values,
            } => f
                .debug_struct("SetParam")
                .field("target", target)
                .field("name", name)
                .field("values", values)
                .finish(),
        }
    }
}

/// What applying an event did.
#[derive(Clone, Debug, PartialEq)]
pub struct Applied {
    /// Old-to-new layout map for structural events, `None` for parameter events.
    pub layout_map: Option<LayoutMap>,
    /// The handle of an added component.
    pub added: Option<Handle>,
    /// Every removed component (the target first, then its constraints and couplings).
    pub removed: Vec<Handle>,
}

impl Composition {
    /// The handle a [`ComponentRef`] names now.
    pub fn resolve(&self, r: &ComponentRef) -> Result<Handle, ComposeError> {
        match r {
            ComponentRef::Handle(h) if self.contains(*h) => Ok(*h),
            ComponentRef::Handle(h) => Err(ComposeError::UnknownHandle(*h)),
            ComponentRef::Name(n) => self.handle(n),
        }
    }

    /// Applies one event. On error the composition is unchanged.
    pub fn apply(&mut self, event: Event) -> Result<Applied, ComposeError> {
        self.apply_retiring(event).map(|(applied, _)| applied)
    }

    /// [`Composition::apply`], handing back the components a removal took out
    /// ([`Composition::retire`]; empty for every other event).
    pub fn apply_retiring(
        &mut self,
        event: Event,
    ) -> Result<(Applied, Vec<Retired>), ComposeError> {
        // In a sequence of events the layout after one is the layout before the next.
        let (relayouts, before) = self.take_layout_after_event();
        let result = self.apply_from(event, &before);
        if !matches!(&result, Ok((a, _)) if a.layout_map.is_some()) {
            // Refused or a parameter event: current unless something relaid out after all.
            self.keep_layout_after_event(relayouts, before);
        }
        result
    }

    fn apply_from(
        &mut self,
        event: Event,
        before: &LayoutSnapshot,
    ) -> Result<(Applied, Vec<Retired>), ComposeError> {
        let (added, removed) = match event {
            Event::AddAgent { component, options } => {
                (Some(self.add_agent(component, options)?), Vec::new())
            }
            Event::AddConstraint {
                component,
                agent,
                options,
            } => {
                let a = self.resolve(&agent)?;
                (
                    Some(self.add_constraint(component, a, options)?),
                    Vec::new(),
                )
            }
            Event::AddCoupling {
                component,
                i,
                j,
                options,
            } => {
                let (i, j) = (self.resolve(&i)?, self.resolve(&j)?);
                (
                    Some(self.add_coupling(component, i, j, options)?),
                    Vec::new(),
                )
            }
            Event::Remove { target } => {
                let h = self.resolve(&target)?;
                let retired = self.retire(h)?;
                let removed = retired.iter().map(|r| r.handle).collect();
                let applied = Applied {
                    layout_map: Some(self.map_from(before)),
                    added: None,
                    removed,
                };
                return Ok((applied, retired));
            }
            Event::SetParam {
                target,
                name,
                values,
            } => {
                let h = self.resolve(&target)?;
                self.set_param(h, &name, &values)?;
                let applied = Applied {
                    layout_map: None,
                    added: None,
                    removed: Vec::new(),
                };
                return Ok((applied, Vec::new()));
            }
        };
        let applied = Applied {
            layout_map: Some(self.map_from(before)),
            added,
            removed,
        };
        Ok((applied, Vec::new()))
    }
}

/// Creates a thread-safe event queue: the sender is cloneable and can be moved to other
/// threads; the receiver is polled by the control loop.
pub fn channel() -> (EventSender, EventReceiver) {
    let (tx, rx) = mpsc::channel();
    (EventSender(tx), EventReceiver(rx))
}

/// Sending half of the event queue (clone it for every producer thread).
#[derive(Clone, Debug)]
pub struct EventSender(mpsc::Sender<Event>);

impl EventSender {
    /// Queues an event; hands it back if the receiver is gone.
    pub fn send(&self, event: Event) -> Result<(), Event> {
        self.0.send(event).map_err(|e| e.0)
    }
}

/// Receiving half of the event queue, owned by the control loop.
///
/// Built on `std::sync::mpsc` (an unbounded lock-free list of blocks since Rust 1.67): the
/// senders allocate the blocks; [`EventReceiver::try_next`] on an empty queue reads two atomic
/// indices and returns, without locking and without allocating (checked by a test with the
/// counting allocator).
#[derive(Debug)]
pub struct EventReceiver(mpsc::Receiver<Event>);

impl EventReceiver {
    /// The next queued event, if any; never blocks. `None` also when every sender is gone.
    pub fn try_next(&self) -> Option<Event> {
        self.0.try_recv().ok()
    }
}

/// Events due at given times, popped in time order (equal times in insertion order).
///
/// Generic over the event type so that a closed loop can schedule its own events (e.g. an
/// agent together with its plant); the default is [`Event`].
#[derive(Debug)]
pub struct TimedEvents<E = Event> {
    /// Sorted by decreasing time, so that the next due event is popped from the back.
    events: Vec<(f64, E)>,
}

impl<E> Default for TimedEvents<E> {
    fn default() -> Self {
        Self { events: Vec::new() }
    }
}

impl<E> TimedEvents<E> {
    /// An empty list.
    pub fn new() -> Self {
        Self::default()
    }

    /// Schedules `event` at `time`; a NaN time is refused and the event handed back.
    pub fn push(&mut self, time: f64, event: E) -> Result<(), E> {
        if time.is_nan() {
            return Err(event);
        }
        // Before every event with time <= `time`: later than those of equal time.
        let at = self.events.partition_point(|(t, _)| *t > time);
        self.events.insert(at, (time, event));
        Ok(())
    }

    /// The next event with `time <= t`, if any (no allocation).
    pub fn pop_due(&mut self, t: f64) -> Option<E> {
        match self.events.last() {
            Some((time, _)) if *time <= t => self.events.pop().map(|(_, e)| e),
            _ => None,
        }
    }

    /// Time of the next event.
    pub fn next_time(&self) -> Option<f64> {
        self.events.last().map(|(t, _)| *t)
    }

    /// Number of scheduled events.
    pub fn len(&self) -> usize {
        self.events.len()
    }

    /// Nothing scheduled.
    pub fn is_empty(&self) -> bool {
        self.events.is_empty()
    }
}
