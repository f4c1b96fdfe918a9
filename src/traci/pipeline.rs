//! Pipelining: several commands (setters, a step, getters) in one message and one round trip.
//!
//! ```no_run
//! # use dqgat::traci::{simulation, vehicle, Client, Pipeline, TraciError};
//! # async fn demo(client: &mut Client) -> Result<(), TraciError> {
//! let mut p = Pipeline::new();
//! p.push(vehicle::set_speed("ego", 5.0));
//! let step = p.push(simulation::step());
//! let t = p.push(simulation::time());
//! let mut replies = client.run(&mut p).await?;
//! let subscriptions = replies.take(step)?;
//! let time = replies.take(t)?;
//! # Ok(()) }
//! ```
//! SUMO executes a message's commands in order, except the step: it runs all the others first and the
//! step last (and answers it last). So setters act on the step and getters see the state before it;
//! what the step produced arrives through subscriptions. A pipeline holds at most one step.

use super::codec::Writer;
use super::error::TraciError;
use super::request::Request;
use super::response::{Expect, Refusal, Reply};
use std::marker::PhantomData;

/// A batch of commands being built; reusable (`clear`) so a step loop does not reallocate.
#[derive(Default)]
pub struct Pipeline {
    framed: Writer,
    scratch: Writer,
    pub(crate) commands: Vec<(u8, Expect)>,
    pub(crate) names: Vec<String>,
}

/// Where one command's output will be in the [`Replies`].
#[must_use = "take the output (or error) from the replies"]
pub struct Slot<R> {
    index: usize,
    _request: PhantomData<fn() -> R>,
}

impl Pipeline {
    /// An empty pipeline.
    pub fn new() -> Self {
        Self::default()
    }

    /// Appends one command; its output is taken from the [`Replies`] through the returned [`Slot`].
    pub fn push<R: Request>(&mut self, request: R) -> Slot<R> {
        self.scratch.clear();
        let id = request.encode(&mut self.scratch);
        self.framed.command(id, self.scratch.as_bytes());
        self.commands.push((id, request.expect()));
        self.names.push(request.describe());
        Slot { index: self.commands.len() - 1, _request: PhantomData }
    }

    /// SUMO answers only one step per message (it runs the others' commands first, then one step).
    pub(crate) fn step_count(&self) -> usize {
        self.commands.iter().filter(|(_, e)| *e == Expect::Step).count()
    }

    /// Refuses, before anything is sent, a pipeline SUMO cannot answer: more than one step. That
    /// is the caller's mistake, not SUMO's, hence [`TraciError::Misuse`].
    pub(crate) fn check(&self) -> Result<(), TraciError> {
        if self.step_count() > 1 {
            return Err(TraciError::Misuse {
                command: self.describe(),
                message: "at most one simulation step per pipeline (SUMO answers only one per message)".into(),
            });
        }
        Ok(())
    }

    /// Number of commands in the batch.
    pub fn len(&self) -> usize {
        self.commands.len()
    }

    /// True when the batch holds no command.
    pub fn is_empty(&self) -> bool {
        self.commands.is_empty()
    }

    /// Removes every command, keeping the buffers for the next batch.
    pub fn clear(&mut self) {
        self.framed.clear();
        self.commands.clear();
        self.names.clear();
    }

    pub(crate) fn bytes(&self) -> &[u8] {
        self.framed.as_bytes()
    }

    /// A description of the whole batch for fatal errors.
    pub(crate) fn describe(&self) -> String {
        match self.names.as_slice() {
            [one] => one.clone(),
            names => format!("[{}]", names.join(", ")),
        }
    }
}

/// The outcome of every command of a pipeline; each is taken once through its [`Slot`].
pub struct Replies {
    results: Vec<Option<Result<Reply, Refusal>>>,
    names: Vec<String>,
}

impl Replies {
    pub(crate) fn new(results: Vec<Result<Reply, Refusal>>, names: Vec<String>) -> Self {
        Self { results: results.into_iter().map(Some).collect(), names }
    }

    /// The command's typed output, or SUMO's refusal of it (a command-tier error).
    pub fn take<R: Request>(&mut self, slot: Slot<R>) -> Result<R::Output, TraciError> {
        let command = || self.names[slot.index].clone();
        match self.results[slot.index].take().expect("each slot is taken once") {
            Ok(reply) => R::output(reply).map_err(|mismatch| TraciError::Type { command: command(), mismatch }),
            Err(refusal) => Err(TraciError::Command {
                command: command(),
                message: refusal.message,
                not_implemented: refusal.result == super::constants::RTYPE_NOTIMPLEMENTED,
            }),
        }
    }
}
