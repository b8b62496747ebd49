//! End to end, as a person uses it: the real binary in a real X window (Xvfb, software
//! Vulkan), real mouse clicks from xdotool, screenshots taken by the scene (F12), pixels
//! checked. Screenshots and frame-time figures are kept in `target/e2e/`.
//!
//! Timeline: start Xvfb -> start `arm_ik` -> wait for its `ready` line (which says where the
//! canvas is on screen) -> click a reachable point -> wait for `run reached` -> F12 ->
//! click an unreachable point -> wait for `run best_effort` -> F12 -> Ctrl+Q, read the
//! frame-time line.
//!
//! Needs `Xvfb`, `xdotool` and a Vulkan driver (`.ci/run` installs them). Where `Xvfb` is
//! missing the test says so and passes, except under CI (`CI` set), where it fails.
//! `ARM_IK_UPDATE_SCREENSHOT=1` copies the first screenshot to `docs/screenshot.png`.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::time::{Duration, Instant};

/// The window tests share the CPU-bound software renderer: one at a time.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Kills the child when dropped, so a failed check leaves no process behind.
struct Killed(Child);

impl Drop for Killed {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn have(tool: &str) -> bool {
    Command::new("sh")
        .args(["-c", &format!("command -v {tool}")])
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn start_xvfb() -> (Killed, String) {
    let display = (90..200)
        .find(|n| {
            !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
                && !Path::new(&format!("/tmp/.X{n}-lock")).exists()
        })
        .expect("a free X display number");
    let child = Command::new("Xvfb")
        .args([
            format!(":{display}"),
            "-screen".into(),
            "0".into(),
            "1280x800x24".into(),
            "-nolisten".into(),
            "tcp".into(),
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("check 'Xvfb starts' failed: cannot run Xvfb");
    let socket = format!("/tmp/.X11-unix/X{display}");
    let started = Instant::now();
    while !Path::new(&socket).exists() {
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "check 'Xvfb starts' failed: no socket {socket} after 20 s"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    (Killed(child), format!(":{display}"))
}

/// The scene's stdout, line by line.
struct Lines(Receiver<String>);

impl Lines {
    fn wait_for(&self, prefix: &str, timeout: Duration, check: &str) -> String {
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.0.recv_timeout(left) {
                Ok(line) if line.starts_with(prefix) => return line,
                Ok(_) => continue,
                Err(RecvTimeoutError::Timeout) => {
                    panic!("check '{check}' failed: no line starting {prefix:?} within {timeout:?}")
                }
                Err(RecvTimeoutError::Disconnected) => {
                    panic!("check '{check}' failed: the scene exited (see target/e2e/scene.log)")
                }
            }
        }
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool")
        .env("DISPLAY", display)
        .args(args)
        .output()
        .expect("xdotool runs");
    assert!(
        out.status.success(),
        "xdotool {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_owned()
}

/// The scene's X window id, focused so that keys reach it.
fn focus_scene_window(display: &str) -> String {
    let found = xdotool(display, &["search", "--name", "^Arm IK$"]);
    let window = found.lines().next().expect("the scene's window").to_owned();
    xdotool(display, &["windowfocus", &window]);
    window
}

/// Presses F12 and reads the screenshot the scene writes to `path`.
fn screenshot(display: &str, lines: &Lines, path: &Path) -> Shot {
    xdotool(display, &["key", "F12"]);
    lines.wait_for(
        "arm_ik: screenshot",
        Duration::from_secs(20),
        "screenshot taken",
    );
    Shot::load(path)
}

/// Maps world points to window pixels from the scene's `ready` line.
struct Mapping {
    px: [f32; 4],
    world: [f32; 4],
    panel: f32,
}

impl Mapping {
    fn parse(line: &str) -> Self {
        let field = |name: &str| -> Vec<f32> {
            let value = line
                .split_whitespace()
                .find_map(|w| w.strip_prefix(name))
                .unwrap_or_else(|| panic!("ready line lacks {name}: {line}"));
            value
                .split(',')
                .map(|v| v.parse().expect("a number"))
                .collect()
        };
        let px = field("canvas_px=");
        let world = field("world=");
        Self {
            px: [px[0], px[1], px[2], px[3]],
            world: [world[0], world[1], world[2], world[3]],
            panel: field("panel_px=")[0],
        }
    }

    /// World (x, y) to window pixel (x right, y down).
    fn to_px(&self, x: f32, y: f32) -> (f32, f32) {
        let [x0, y0, x1, y1] = self.px;
        let [wx0, wy0, wx1, wy1] = self.world;
        (
            x0 + (x - wx0) / (wx1 - wx0) * (x1 - x0),
            y0 + (wy1 - y) / (wy1 - wy0) * (y1 - y0),
        )
    }
}

struct Shot {
    width: usize,
    height: usize,
    rgb: Vec<[u8; 3]>,
}

impl Shot {
    /// Reads a PNG, waiting for the scene to finish writing it.
    fn load(path: &Path) -> Self {
        let started = Instant::now();
        loop {
            if let Some(shot) = Self::try_load(path) {
                return shot;
            }
            assert!(
                started.elapsed() < Duration::from_secs(20),
                "check 'screenshot written' failed: {} missing or unreadable after 20 s",
                path.display()
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn try_load(path: &Path) -> Option<Self> {
        let decoder = png::Decoder::new(BufReader::new(std::fs::File::open(path).ok()?));
        let mut reader = decoder.read_info().ok()?;
        let mut buf = vec![0; reader.output_buffer_size()?];
        let info = reader.next_frame(&mut buf).ok()?;
        let channels = info.color_type.samples();
        let rgb = buf[..info.buffer_size()]
            .chunks(channels)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Some(Self {
            width: info.width as usize,
            height: info.height as usize,
            rgb,
        })
    }

    /// How many pixels within `radius` of (x, y) satisfy `pred`.
    fn count_near(&self, (x, y): (f32, f32), radius: f32, pred: impl Fn([u8; 3]) -> bool) -> usize {
        let mut n = 0;
        let r = radius.ceil() as i64;
        for dy in -r..=r {
            for dx in -r..=r {
                if (dx * dx + dy * dy) as f32 > radius * radius {
                    continue;
                }
                let (px, py) = (x.round() as i64 + dx, y.round() as i64 + dy);
                if px < 0 || py < 0 || px >= self.width as i64 || py >= self.height as i64 {
                    continue;
                }
                if pred(self.rgb[py as usize * self.width + px as usize]) {
                    n += 1;
                }
            }
        }
        n
    }

    fn count_in(&self, x0: usize, x1: usize, pred: impl Fn([u8; 3]) -> bool) -> usize {
        (0..self.height)
            .flat_map(|y| (x0..x1.min(self.width)).map(move |x| (x, y)))
            .filter(|&(x, y)| pred(self.rgb[y * self.width + x]))
            .count()
    }
}

fn yellow(c: [u8; 3]) -> bool {
    c[0] > 200 && c[1] > 170 && c[2] < 110
}

fn blue(c: [u8; 3]) -> bool {
    c[2] > 170 && c[0] < 110 && c[1] > 70 && c[1] < 150
}

fn green(c: [u8; 3]) -> bool {
    c[1] > 150 && c[0] < 120 && c[2] < 130
}

fn arm(c: [u8; 3]) -> bool {
    blue(c) || green(c)
}

fn text(c: [u8; 3]) -> bool {
    c.iter().all(|&v| v > 150)
}

/// Checks of one screenshot: the star at the target, the arm drawn, the panel drawn.
fn check_common(shot: &Shot, star: (f32, f32), map: &Mapping, name: &str) {
    let stars = shot.count_near(star, 10.0, yellow);
    assert!(
        stars >= 60,
        "check '{name}: yellow star at the clicked point' failed: {stars} yellow pixels within 10 px of {star:?}"
    );
    let blues = shot.count_in(0, shot.width, blue);
    assert!(
        blues >= 3000,
        "check '{name}: blue arm pixels present' failed: {blues}"
    );
    let greens = shot.count_in(0, shot.width, green);
    assert!(
        greens >= 500,
        "check '{name}: green envelope pixels present' failed: {greens}"
    );
    let panel_x = shot.width - map.panel as usize;
    let texts = shot.count_in(panel_x + 4, shot.width, text);
    assert!(
        texts >= 1000,
        "check '{name}: inspector panel drawn' failed: {texts} text pixels right of x = {panel_x}"
    );
}

/// Whether the window tests can run here; under CI they must.
fn tools_present() -> bool {
    if have("Xvfb") && have("xdotool") {
        return true;
    }
    assert!(
        std::env::var_os("CI").is_none(),
        "check 'tools present' failed: Xvfb and xdotool are needed (apt-get install xvfb xdotool mesa-vulkan-drivers)"
    );
    eprintln!(
        "skipped: Xvfb or xdotool not installed (apt-get install xvfb xdotool mesa-vulkan-drivers)"
    );
    false
}

/// Starts the scene on `display` in `cwd` with `args`; stderr goes to `log`.
fn start_scene(
    display: &str,
    cwd: &Path,
    log: &Path,
    args: &[&std::ffi::OsStr],
) -> (Killed, Lines) {
    let log = std::fs::File::create(log).unwrap();
    let mut scene = Command::new(env!("CARGO_BIN_EXE_arm_ik"))
        .current_dir(cwd)
        .env("DISPLAY", display)
        .env_remove("WAYLAND_DISPLAY")
        .args([
            "--width",
            "1280",
            "--height",
            "800",
            "--frame-stats",
            "--exit-after-seconds",
            "240",
        ])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(log)
        .spawn()
        .expect("the scene binary starts");
    let stdout = scene.stdout.take().unwrap();
    let (tx, rx) = channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if tx.send(line).is_err() {
                break;
            }
        }
    });
    (Killed(scene), Lines(rx))
}

#[test]
fn a_person_clicks_and_the_arm_reaches() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if !tools_present() {
        return;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let out = root.join("target/e2e");
    std::fs::create_dir_all(&out).unwrap();
    for k in 1..=2 {
        let _ = std::fs::remove_file(out.join(format!("window-{k}.png")));
    }
    let (_xvfb, display) = start_xvfb();
    let shot_path = out.join("window.png");
    let (scene, lines) = start_scene(
        &display,
        &root,
        &out.join("scene.log"),
        &["--screenshot".as_ref(), shot_path.as_os_str()],
    );

    let ready = lines.wait_for("arm_ik: ready", Duration::from_secs(120), "first frame");
    let map = Mapping::parse(&ready);
    // The 7-unit canvas fills the window's 800 px height, centred left of the 310 px panel:
    // a panel whose contents measure wider than it is would shrink and shift it.
    let side = map.px[2] - map.px[0];
    let centre = (map.px[0] + map.px[2]) / 2.0;
    assert!(
        side > 750.0 && (centre - (1280.0 - map.panel) / 2.0).abs() < 5.0 && map.panel < 400.0,
        "check 'canvas framed' failed: side {side}, centre {centre}, panel {}: {ready}",
        map.panel
    );
    let window = focus_scene_window(&display);

    let click = |world: (f32, f32)| -> (f32, f32) {
        let (x, y) = map.to_px(world.0, world.1);
        let (xs, ys) = (format!("{}", x.round()), format!("{}", y.round()));
        xdotool(
            &display,
            &["mousemove", "--window", &window, &xs, &ys, "click", "1"],
        );
        (x.round(), y.round())
    };
    let shoot = |k: u32| -> Shot {
        // The display blend trails the solver by one fixed tick: the drawn hand comes to
        // rest after the run has ended.
        lines.wait_for(
            "arm_ik: drawn still",
            Duration::from_secs(20),
            "the drawn arm comes to rest",
        );
        screenshot(&display, &lines, &out.join(format!("window-{k}.png")))
    };

    // A reachable point up and to the left.
    let star = click((-1.0, 1.5));
    lines.wait_for(
        "arm_ik: run reached",
        Duration::from_secs(60),
        "arm reaches a reachable click",
    );
    let shot = shoot(1);
    check_common(&shot, star, &map, "reachable");
    let tip = shot.count_near(star, 24.0, arm);
    assert!(
        tip >= 40,
        "check 'reachable: arm tip at the star' failed: {tip} arm pixels within 24 px of the star"
    );
    if std::env::var_os("ARM_IK_UPDATE_SCREENSHOT").is_some() {
        std::fs::create_dir_all(root.join("docs")).unwrap();
        std::fs::copy(out.join("window-1.png"), root.join("docs/screenshot.png")).unwrap();
    }

    // Far beyond the 3.9 reach, up and to the left: the arm ends stretched towards it.
    let target = (-2.8_f32, 3.8_f32);
    let star = click(target);
    lines.wait_for(
        "arm_ik: run best_effort",
        Duration::from_secs(60),
        "arm gives up on an unreachable click",
    );
    let shot = shoot(2);
    check_common(&shot, star, &map, "unreachable");
    let base = (0.5_f32, -1.2_f32);
    let (dx, dy) = (target.0 - base.0, target.1 - base.1);
    let len = (dx * dx + dy * dy).sqrt();
    for s in [0.2_f32, 0.4, 0.6, 0.8, 0.95] {
        let along = 3.9 * s / len;
        let p = map.to_px(base.0 + dx * along, base.1 + dy * along);
        let n = shot.count_near(p, 5.0, arm);
        assert!(
            n >= 5,
            "check 'unreachable: arm stretched towards the target' failed at {:.0} % of the reach, pixel {p:?}: {n} arm pixels",
            s * 100.0
        );
    }
    let beyond = map.to_px(base.0 + dx * 4.3 / len, base.1 + dy * 4.3 / len);
    assert_eq!(
        shot.count_near(beyond, 4.0, arm),
        0,
        "check 'unreachable: nothing drawn past the reach' failed"
    );

    xdotool(&display, &["key", "ctrl+q"]);
    let stats = lines.wait_for(
        "arm_ik: frame stats",
        Duration::from_secs(30),
        "scene exits on Ctrl+Q",
    );
    std::fs::write(out.join("frame-stats.txt"), format!("{stats}\n")).unwrap();
    eprintln!("{stats}");
    drop(scene);
}

/// Waits until `path` contains `needle` (the scene's log), failing with `check` otherwise.
fn wait_for_log(path: &Path, needle: &str, timeout: Duration, check: &str) {
    let started = Instant::now();
    loop {
        if std::fs::read_to_string(path).is_ok_and(|t| t.contains(needle)) {
            return;
        }
        assert!(
            started.elapsed() < timeout,
            "check '{check}' failed: {needle:?} not in {} after {timeout:?}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// Bad input must not hurt: a bad save of the arm file, a good save, the window resized to
/// 1×1 and back, then a thousand clicks anywhere (the panel's buttons included); the scene
/// keeps running, draws, and quits cleanly.
#[test]
fn the_scene_survives_bad_files_resizes_and_a_thousand_clicks() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    if !tools_present() {
        return;
    }
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // The scene runs in a scratch folder, so that a click on Save writes there.
    let work = root.join("target/e2e/robust");
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(&work).unwrap();
    let arm_path = work.join("arm.ron");
    let good = std::fs::read_to_string(root.join("assets/arm.ron")).unwrap();
    std::fs::write(&arm_path, &good).unwrap();
    // The log and the screenshots outside the arm folder, which the scene watches: a file
    // written there as the scene quits (its last log lines, a screenshot) is an event Bevy's
    // watcher sends after its receiver is gone, a panic in Bevy's own thread at exit.
    let shots = root.join("target/e2e/robust-shots");
    let _ = std::fs::remove_dir_all(&shots);
    std::fs::create_dir_all(&shots).unwrap();
    let log = shots.join("scene.log");
    let shot = shots.join("robust.png");
    let (_xvfb, display) = start_xvfb();
    let (mut scene, lines) = start_scene(
        &display,
        &work,
        &log,
        &[
            "--arm".as_ref(),
            arm_path.as_os_str(),
            "--screenshot".as_ref(),
            shot.as_os_str(),
        ],
    );
    let ready = lines.wait_for("arm_ik: ready", Duration::from_secs(120), "first frame");
    let map = Mapping::parse(&ready);
    let window = focus_scene_window(&display);

    std::fs::write(&arm_path, good.replace("links: [", "links: [ oops")).unwrap();
    wait_for_log(
        &log,
        "keeping the arm loaded before",
        Duration::from_secs(10),
        "bad save reported",
    );
    std::fs::write(&arm_path, good.replace("max_deg: 80.0", "max_deg: 60.0")).unwrap();
    wait_for_log(
        &log,
        "reloaded",
        Duration::from_secs(10),
        "good save reloads",
    );

    xdotool(&display, &["windowsize", &window, "1", "1"]);
    lines.wait_for(
        "arm_ik: window 1x1",
        Duration::from_secs(10),
        "the window shrinks to 1x1",
    );
    xdotool(&display, &["windowsize", &window, "1280", "800"]);
    lines.wait_for(
        "arm_ik: window 1280x800",
        Duration::from_secs(10),
        "the window grows back",
    );
    if let Some(status) = scene.0.try_wait().unwrap() {
        panic!(
            "check 'survives a 1x1 window' failed: the scene exited ({status}); see {}",
            log.display()
        );
    }

    // A thousand clicks, spread over the whole window, in batches of one xdotool call. They
    // go to screen positions over the window (not to its id), so what is checked is that
    // the scene survives them, whatever X does with the window meanwhile.
    let geometry = xdotool(&display, &["getwindowgeometry", "--shell", &window]);
    let origin = |key: &str| -> u64 {
        geometry
            .lines()
            .find_map(|l| l.strip_prefix(key))
            .and_then(|v| v.parse().ok())
            .unwrap_or(0)
    };
    let (ox, oy) = (origin("X="), origin("Y="));
    let mut seed = 12345_u64;
    for batch in 0..10 {
        let mut args: Vec<String> = Vec::new();
        for _ in 0..100 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = ox + (seed >> 33) % 1280;
            let y = oy + (seed >> 13) % 800;
            // 20 ms apart (xdotool's default is 100 ms): about one click a frame.
            args.extend([
                "mousemove".into(),
                x.to_string(),
                y.to_string(),
                "click".into(),
                "--delay".into(),
                "20".into(),
                "1".into(),
            ]);
        }
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        xdotool(&display, &args);
        if let Some(status) = scene.0.try_wait().unwrap() {
            panic!(
                "check 'survives a thousand clicks' failed: the scene exited ({status}) during batch {batch}; see {}",
                log.display()
            );
        }
    }
    // A click on the canvas, then a look. (Keyboard focus stays on the scene's window:
    // with no window manager, clicks do not move it.)
    let star = map.to_px(-1.0, 1.5);
    let (sx, sy) = (ox + star.0.round() as u64, oy + star.1.round() as u64);
    xdotool(
        &display,
        &["mousemove", &sx.to_string(), &sy.to_string(), "click", "1"],
    );
    // No wait for the arm: the random clicks may have paused the solver, or left a popup
    // that takes this click. The screenshot key is handled after the click, in a later
    // frame, and what is checked is that the scene still draws.
    let picture = screenshot(&display, &lines, &shots.join("robust-1.png"));
    let yellows = picture.count_in(0, picture.width, yellow);
    assert!(
        yellows >= 60,
        "check 'star still drawn' failed: {yellows} yellow pixels"
    );
    let arms = picture.count_in(0, picture.width, arm);
    assert!(
        arms >= 2000,
        "check 'arm still drawn' failed: {arms} arm pixels"
    );

    xdotool(&display, &["key", "ctrl+q"]);
    lines.wait_for(
        "arm_ik: frame stats",
        Duration::from_secs(30),
        "scene exits on Ctrl+Q",
    );
    let status = scene.0.wait().unwrap();
    assert!(status.success(), "check 'clean exit' failed: {status}");
    let text = std::fs::read_to_string(&log).unwrap();
    assert!(
        !text.contains("panicked"),
        "check 'no panic' failed: see {}",
        log.display()
    );
}
