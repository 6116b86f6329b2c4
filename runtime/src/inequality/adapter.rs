//! The adapted rewards of a composition's auxiliary-variable blocks, for a control loop
//! ([`crate::closed_loop::ClosedLoop`] runs one): each block's reward follows its
//! [`AdaptiveReward`] rule, written into the composition before every update and advanced
//! from the update's `||F||` after it.
//!
//! A block is adapted either because its reward was left to the default (the DSL's
//! `auxiliary()` without `reward`, [`InequalityMethod::Auxiliary`]'s `adapt_reward`) or
//! because the loop was asked to adapt every block. The user's value wins: a reward set by
//! someone else than the adapter (an event, a hook) ends that block's adaptation.
//!
//! Registering ([`RewardAdapter::adapt`]) allocates and belongs to the set-up; writing and
//! advancing never allocate.

use super::AdaptiveReward;
use crate::component::InequalityMethod;
use crate::compose::{ComposeError, Composition, ParamIndex};

/// Which auxiliary blocks [`RewardAdapter::adapt`] adapts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Blocks {
    /// Those whose reward was left to the default: not written in the DSL (`adapt_reward`)
    /// and still at the component's default value (not set when it was added or since).
    Unwritten,
    /// Every auxiliary block.
    All,
}

/// One adapted reward.
#[derive(Clone, Copy, Debug)]
struct Adapted {
    index: ParamIndex,
    rule: AdaptiveReward,
    /// The reward for the next update.
    reward: f64,
    /// The value last written: a different value found in the composition was set by
    /// someone else (the hook).
    written: f64,
    /// Set by the user (an event or the hook): no longer adapted, the user's value stays.
    held: bool,
}

/// The adapted rewards of one composition (see the module documentation).
#[derive(Clone, Debug, Default)]
pub struct RewardAdapter {
    rewards: Vec<Adapted>,
}

impl RewardAdapter {
    /// Adapts the reward of every auxiliary block of `composition`'s components that
    /// `blocks` selects, by the rule `rule(floor)`, `floor` being the block's reward as it
    /// stands (its written or default value). Sets each reward to its rule's start, so that
    /// an initialisation after this call solves at it. A block adapted already keeps its
    /// floor and takes the new rule (restarting at its start). A rule that fails
    /// [`AdaptiveReward::validate`] leaves that block's reward fixed. Returns the number of
    /// adapted blocks. Allocates: set-up only.
    pub fn adapt(
        &mut self,
        composition: &mut Composition,
        blocks: Blocks,
        rule: impl Fn(f64) -> AdaptiveReward,
    ) -> Result<usize, ComposeError> {
        self.register(composition, blocks, &rule, true)
    }

    /// [`RewardAdapter::adapt`] with [`Blocks::Unwritten`] for the blocks not adapted yet
    /// (components added since, e.g. by events): the adapted ones keep their course. Call it
    /// after the composition changed and before the solver adopts the new layout, so that
    /// the new rows start at their rule's start. Allocates (event phase).
    pub fn adapt_added(
        &mut self,
        composition: &mut Composition,
        rule: impl Fn(f64) -> AdaptiveReward,
    ) -> Result<usize, ComposeError> {
        self.register(composition, Blocks::Unwritten, &rule, false)
    }

    fn register(
        &mut self,
        composition: &mut Composition,
        blocks: Blocks,
        rule: &dyn Fn(f64) -> AdaptiveReward,
        restart_known: bool,
    ) -> Result<usize, ComposeError> {
        for k in 0..composition.handles().len() {
            let h = composition.handles()[k];
            let info = composition.info(h)?;
            for block in info.inequalities {
                let InequalityMethod::Auxiliary {
                    reward,
                    adapt_reward,
                    ..
                } = block.method
                else {
                    continue;
                };
                let Some(p) = info.params.iter().find(|p| p.offset == reward) else {
                    continue;
                };
                let index = composition.param_index(h, p.name)?;
                let default = info.default_params.get(reward).copied();
                let at_default = composition.param_at(index)?[0].to_bits()
                    == default.map(f64::to_bits).unwrap_or(u64::MAX);
                if blocks == Blocks::Unwritten && !(adapt_reward && at_default) {
                    continue;
                }
                let known = self.rewards.iter().position(|a| a.index == index);
                if known.is_some() && !restart_known {
                    continue;
                }
                let floor = match known {
                    Some(k) => self.rewards[k].rule.floor,
                    None => composition.param_at(index)?[0],
                };
                let rule = rule(floor);
                if rule.validate().is_err() {
                    // With the documented rule only a floor so large that its start overflows.
                    continue;
                }
                composition.set_param_at(index, &[rule.start])?;
                let adapted = Adapted {
                    index,
                    rule,
                    reward: rule.start,
                    written: rule.start,
                    held: false,
                };
                match known {
                    Some(k) => self.rewards[k] = adapted,
                    None => self.rewards.push(adapted),
                }
            }
        }
        Ok(self.rewards.len())
    }

    /// Ends every adaptation and sets each adapted reward back to its floor (the value it had
    /// when it was adapted). Returns how many were adapted.
    pub fn fix(&mut self, composition: &mut Composition) -> usize {
        let n = self.rewards.len();
        for a in self.rewards.drain(..) {
            // A removed component's reward is skipped.
            let _ = composition.set_param_at(a.index, &[a.rule.floor]);
        }
        n
    }

    /// Number of adapted blocks (held ones included).
    pub fn len(&self) -> usize {
        self.rewards.len()
    }

    /// No block is adapted.
    pub fn is_empty(&self) -> bool {
        self.rewards.is_empty()
    }

    /// Whether the reward parameter `index` is adapted (and not held).
    pub fn adapts(&self, index: ParamIndex) -> bool {
        self.rewards.iter().any(|a| a.index == index && !a.held)
    }

    /// Ends the adaptation of the reward parameter `index` (the user set it); true if it was
    /// adapted.
    pub fn hold(&mut self, index: ParamIndex) -> bool {
        let mut found = false;
        for a in self.rewards.iter_mut().filter(|a| a.index == index) {
            a.held = true;
            found = true;
        }
        found
    }

    /// Writes each reward for the next update, unless the user has set the parameter since
    /// it was last written: then that block is held at the user's value from now on.
    /// Allocation-free.
    pub fn write(&mut self, composition: &mut Composition) {
        for a in self.rewards.iter_mut().filter(|a| !a.held) {
            // A removed component's reward is skipped.
            let Ok(&[current]) = composition.param_at(a.index) else {
                continue;
            };
            if current.to_bits() != a.written.to_bits() {
                a.held = true;
                continue;
            }
            // Valid by construction (a scalar, resolved).
            let _ = composition.set_param_at(a.index, &[a.reward]);
            a.written = a.reward;
        }
    }

    /// Advances every reward after an update with residual `f_norm` (NaN after a failed
    /// update: the rewards hold). Allocation-free.
    pub fn advance(&mut self, f_norm: f64) {
        for a in self.rewards.iter_mut().filter(|a| !a.held) {
            a.reward = a.rule.next(a.reward, f_norm);
        }
    }
}
