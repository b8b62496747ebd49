//! Whether a body could measure otherwise than it last did. A measure walks every chain of
//! the body up to its root and reads every joint's and link's `Transform` and limits: most
//! of a tracking body's tick, were it done each tick and each frame. What it read is kept
//! ([`Read`]), and the body is measured again only where something of it changed since: its
//! chains, an entity of their walks (a `Transform`, a parent, a joint's component), or a
//! chain's goal components other than its target; the body's own writes, which make every
//! joint's components changed, are told apart by their tick. A measure that depends on what
//! moves every tick (a pole, or twins whose order their targets are still to decide) is
//! done each time.

use std::num::NonZeroU32;

use bevy::ecs::change_detection::Tick;
use bevy::ecs::system::SystemParam;
use bevy::prelude::*;

use super::{IkPriority, IkSlider};
use crate::plugin::components::{IkChain, IkJoint};
use crate::plugin::goals::{IkAim, IkBend, IkSoftReach, IkSpeedLimit, IkWeight};

/// What a body's measure read, to tell whether it could read otherwise now.
#[derive(Debug, Clone, Default, PartialEq)]
pub(super) struct Read {
    /// The body's chains as its relationship listed them.
    members: Vec<Entity>,
    /// Every entity the chains' walks went through: whether it turned and whether it slid.
    walked: Vec<(Entity, bool, bool)>,
    /// What each chain's components gave the shape.
    chains: Vec<(Entity, ChainRead)>,
    /// Whether the measure depends on what moves every tick.
    each_time: bool,
}

/// What a chain's components give its body's shape (its target aside).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ChainRead {
    offset: [u32; 2],
    max_joints: Option<NonZeroU32>,
    constraints: bool,
    threshold: u32,
    /// Which of `IkPriority`, `IkAim`, `IkSpeedLimit`, `IkBend`, `IkSoftReach` and
    /// `IkWeight` it has.
    has: [bool; 6],
}

/// A chain's components, with their change ticks.
type ChainTicks = (
    Ref<'static, IkChain>,
    Option<Ref<'static, IkPriority>>,
    Option<Ref<'static, IkAim>>,
    Option<Ref<'static, IkSpeedLimit>>,
    Option<Ref<'static, IkBend>>,
    Option<Ref<'static, IkSoftReach>>,
    Option<Ref<'static, IkWeight>>,
);

/// An entity of a chain's walk, with its change ticks.
type WalkTicks = (
    Ref<'static, Transform>,
    Option<Ref<'static, ChildOf>>,
    Option<Ref<'static, IkJoint>>,
    Option<Ref<'static, IkSlider>>,
);

/// The change ticks of what a body's measure reads.
#[derive(SystemParam)]
pub(super) struct Watch<'w, 's> {
    chains: Query<'w, 's, ChainTicks>,
    walked: Query<'w, 's, WalkTicks>,
}

impl ChainRead {
    fn of(item: &<ChainTicks as bevy::ecs::query::QueryData>::Item<'_, '_>) -> Self {
        let (ik, priority, aim, speed, bend, soft, weight) = item;
        Self {
            offset: ik.offset.to_array().map(f32::to_bits),
            max_joints: ik.max_joints,
            constraints: ik.settings.constraints,
            threshold: ik.settings.threshold.to_bits(),
            has: [
                priority.is_some(),
                aim.is_some(),
                speed.is_some(),
                bend.is_some(),
                soft.is_some(),
                weight.is_some(),
            ],
        }
    }
}

impl Read {
    /// What a measure of the chains `members`, whose walks went through `walked`, read;
    /// `undecided`: twins stand in their spawning's order (see `order_chains`).
    pub(super) fn of(
        members: &[Entity],
        walked: impl Iterator<Item = Entity>,
        watch: &Watch,
        undecided: bool,
    ) -> Self {
        let mut read = Self {
            members: members.to_vec(),
            each_time: undecided,
            ..Self::default()
        };
        for e in walked {
            if read.walked.iter().any(|w| w.0 == e) {
                continue;
            }
            let (joint, slider) = watch
                .walked
                .get(e)
                .map_or((false, false), |(_, _, j, s)| (j.is_some(), s.is_some()));
            read.walked.push((e, joint, slider));
        }
        for &chain in members {
            let Ok(item) = watch.chains.get(chain) else {
                read.each_time = true;
                continue;
            };
            // A pole's side is read from where it and the target stand, each time.
            let pole = item.4.as_deref().is_some_and(|bend| {
                matches!(bend, IkBend::TowardPoint(_) | IkBend::TowardEntity(_))
            });
            read.each_time |= pole;
            read.chains.push((chain, ChainRead::of(&item)));
        }
        read
    }

    /// Whether a measure now of the chains `members` would read what this one read: nothing
    /// it reads changed after `since` (up to `now`).
    pub(super) fn holds(
        &self,
        members: &[Entity],
        watch: &Watch,
        (since, now): (Tick, Tick),
    ) -> bool {
        let newer = |tick: Tick| tick.is_newer_than(since, now);
        if self.each_time || members != self.members {
            return false;
        }
        let chains_hold = self.chains.iter().all(|&(chain, read)| {
            let Ok(item) = watch.chains.get(chain) else {
                return false;
            };
            let (_, priority, aim, speed, bend, soft, weight) = &item;
            let goals_changed = [
                priority.as_ref().map(Ref::last_changed),
                aim.as_ref().map(Ref::last_changed),
                speed.as_ref().map(Ref::last_changed),
                bend.as_ref().map(Ref::last_changed),
                soft.as_ref().map(Ref::last_changed),
                weight.as_ref().map(Ref::last_changed),
            ]
            .into_iter()
            .flatten()
            .any(newer);
            ChainRead::of(&item) == read && !goals_changed
        });
        chains_hold
            && self.walked.iter().all(|&(e, joint, slider)| {
                let Ok((transform, parent, j, s)) = watch.walked.get(e) else {
                    return false;
                };
                j.is_some() == joint
                    && s.is_some() == slider
                    && !newer(transform.last_changed())
                    && parent.is_some_and(|p| !newer(p.last_changed()))
                    && j.is_none_or(|j| !newer(j.last_changed()))
                    && s.is_none_or(|s| !newer(s.last_changed()))
            })
    }
}
