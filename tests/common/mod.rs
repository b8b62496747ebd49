//! What the plugin's headless tests share: the app, and reading back what Bevy drew.

use bevy::prelude::*;
use bevy::time::TimeUpdateStrategy;
use bevy_ik2d::prelude::*;

/// `MinimalPlugins`, `TransformPlugin` and `IkPlugin`, one fixed tick per `app.update()`
/// (manual time of exactly one fixed step), past the first frame (whose time delta is
/// zero: no fixed tick yet).
pub fn create_app() -> App {
    let mut app = App::new();
    app.add_plugins((MinimalPlugins, TransformPlugin, IkPlugin::default()));
    let step = app.world().resource::<Time<Fixed>>().timestep();
    app.insert_resource(TimeUpdateStrategy::ManualDuration(step));
    app.update();
    app
}

pub fn status(app: &App, chain: Entity) -> IkStatus {
    app.world()
        .get::<IkStatus>(chain)
        .expect("a status")
        .clone()
}

/// The end effector as Bevy draws it: the chain entity's propagated transform applied to
/// its offset.
pub fn drawn_tip(app: &App, chain: Entity) -> Vec2 {
    let offset = app.world().get::<IkChain>(chain).unwrap().offset;
    let global = app.world().get::<GlobalTransform>(chain).unwrap();
    global.transform_point(offset.extend(0.0)).truncate()
}

/// An entity's world position as Bevy propagated it.
pub fn world_point(app: &App, e: Entity) -> Vec2 {
    app.world()
        .get::<GlobalTransform>(e)
        .unwrap()
        .translation()
        .truncate()
}
