//! The plugin as a game uses it, through the prelude only, on hierarchies built the way
//! games build them: `MinimalPlugins`, `TransformPlugin` and `IkPlugin` on manual time, and
//! every measure taken of what Bevy propagated (`GlobalTransform`), as a renderer draws it.
//!
//! One test binary (each links Bevy), a module per topic:
//! - [`api`]: components, statuses, events and invalid input, tick by tick;
//! - [`motion`]: speed limits at any tick rate, tracking, soft reach, IK over a real
//!   `AnimationPlayer`, the gizmos;
//! - [`sleep`]: chains that arrive sleep, and every cause wakes them;
//! - [`drawn`]: every drawn frame on its targets at 30, 60 and 144 fps over the 64 Hz tick;
//! - [`bodies`]: chains that share joints, priorities, the slider, mirroring, spawn order;
//! - [`lanes`]: crowds in SIMD lanes draw what they draw without;
//! - [`harness`]: what they share.

mod api;
mod bodies;
mod drawn;
mod harness;
mod lanes;
mod motion;
mod sleep;
mod walk;
