"""A picture of what the live view shows, drawn here from a job's recording (no Foxglove app).

    MUJOCO_GL=egl .venv/bin/python -m betty_bringup.view_picture OUT/run.mcap --out view.png

The panels a Foxglove layout on `betty draw --view` would hold, from the same messages the
live view turns into its channels: the 3D scene (the robot at the last /joint_states, the
board, the drawing area and the plan's lines of /betty/scene, from live_view's own
functions; the robot drawn by MuJoCo from the model that the URDF is generated from, at the
twin's overview camera), the photo, the line art, the ink of the last /betty/sheet_image,
and the last /diagnostics as the Log panel lists them. It is a rendering made here, not a
screenshot of the Foxglove app.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np

from betty_bringup import live_view

WIDTH_PX, HEIGHT_PX = 960, 720          # the 3D panel
LOG_LINES = 9


def read_run(path) -> dict:
    """The messages of a run.mcap the picture needs -> dict (the last of each, the log)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    topics = ['/joint_states', '/betty/drawing_path', '/betty/face_image', '/betty/face_edges',
              '/betty/sheet_image', '/diagnostics']
    got = {'positions': {}, 'log': []}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=topics):
            if channel.topic == '/joint_states':
                got['positions'].update(zip(msg.name, msg.position))
            elif channel.topic == '/diagnostics':
                for s in msg.status:
                    level = int.from_bytes(s.level, 'little') if isinstance(
                        s.level, bytes) else int(s.level)
                    got['log'].append(live_view.diagnostic_log(
                        level, s.name, s.message, [(kv.key, kv.value) for kv in s.values]))
            elif channel.topic == '/betty/drawing_path':
                got['path'] = np.array([(p.pose.position.x, p.pose.position.y,
                                         p.pose.position.z) for p in msg.poses])
            else:
                got[channel.topic] = msg
    return got


def _image(msg) -> np.ndarray:
    """sensor_msgs/Image (mono8, rgb8, bgr8) -> (H, W, 3) uint8 RGB."""
    data = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
    if msg.encoding == 'mono8':
        return np.repeat(data[:, :msg.width, None], 3, axis=2)
    rgb = data[:, :3 * msg.width].reshape(msg.height, msg.width, 3)
    return rgb[..., ::-1] if msg.encoding == 'bgr8' else rgb


def render_scene(positions: dict, path_m, width_px=WIDTH_PX, height_px=HEIGHT_PX):
    """The robot at `positions` with the plan's lines (live_view.path_lines) -> (H, W, 3)."""
    import mujoco

    from betty_description import default
    from betty_description import mjcf
    model = default()
    m = mjcf.load_model(model)
    d = mujoco.MjData(m)
    for name, q in positions.items():
        j = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, name)
        if j >= 0:
            d.qpos[m.jnt_qposadr[j]] = q
    mujoco.mj_forward(m, d)
    top = model.board.center_m[1] + 0.5 * model.board.size_m[1]
    with mujoco.Renderer(m, height_px, width_px) as renderer:
        renderer.update_scene(d, camera='overview')
        scene = renderer.scene
        down, up = live_view.path_lines(path_m, top, model.board.pen_lift_m) if \
            path_m is not None else ((), ())
        corners = np.asarray(model.drawing_area_corners_m())
        outline = np.stack([corners, np.roll(corners, -1, axis=0)], axis=1)
        for segments, rgba, width in ((outline, live_view.AREA_RGBA, 3.0),
                                      (up, live_view.PEN_UP_RGBA, 1.0),
                                      (down, live_view.PEN_DOWN_RGBA, 2.5)):
            for a, b in segments:
                if scene.ngeom >= scene.maxgeom:
                    break
                geom = scene.geoms[scene.ngeom]
                mujoco.mjv_initGeom(geom, mujoco.mjtGeom.mjGEOM_LINE, np.zeros(3), np.zeros(3),
                                    np.zeros(9), np.array(rgba, np.float32))
                lift = np.array([0.0, 0.0008, 0.0])
                mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_LINE, width, a + lift, b + lift)
                scene.ngeom += 1
        return renderer.render()


def compose(run: dict, out, title: str) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    fig = plt.figure(figsize=(16, 9), dpi=100)
    grid = fig.add_gridspec(3, 3, width_ratios=[2.2, 1, 1], height_ratios=[1, 1, 0.75],
                            left=0.01, right=0.99, top=0.93, bottom=0.01, wspace=0.04,
                            hspace=0.12)
    panels = [(fig.add_subplot(grid[0:2, 0]), render_scene(run['positions'], run.get('path')),
               '3D: URDF at /tf from /joint_states, /betty/scene (board, area, plan)')]
    for spot, topic in (((0, 1), '/betty/face_image'), ((0, 2), '/betty/face_edges'),
                        ((1, 1), '/betty/sheet_image')):
        if topic in run:
            panels.append((fig.add_subplot(grid[spot]), _image(run[topic]), topic))
    for ax, picture, label in panels:
        ax.imshow(picture)
        ax.set_title(label, fontsize=10, loc='left')
        ax.set_xticks([])
        ax.set_yticks([])
    legend = fig.add_subplot(grid[1, 2])
    legend.axis('off')
    legend.text(0.02, 0.95, 'channels (ws://localhost:8765)\n\n'
                '/robot_description  URDF (std_msgs/String)\n/tf  foxglove.FrameTransforms\n'
                '/betty/face_image, face_edges, sheet_image\n   foxglove.RawImage\n'
                '/betty/scene  foxglove.SceneUpdate\n   plan: pen-down dark, pen-up blue\n'
                '/diagnostics  foxglove.Log', va='top', family='monospace', fontsize=9)
    log = fig.add_subplot(grid[2, :])
    log.axis('off')
    log.set_title('Log panel: /diagnostics (the last lines)', fontsize=10, loc='left')
    colours = {'Info': '#333333', 'Warning': '#b8860b', 'Error': '#c0392b'}
    for k, (level, name, text) in enumerate(run['log'][-LOG_LINES:]):
        log.text(0.005, 0.92 - k * 0.105, f'{level.upper():<8} {name:<24} {text}'[:190],
                 family='monospace', fontsize=8.5, color=colours.get(level, 'black'),
                 va='top', transform=log.transAxes)
    fig.suptitle(title, fontsize=11)
    fig.savefig(out)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('recording', help="a job's OUT/run.mcap")
    ap.add_argument('--out', default='live_view.png')
    args = ap.parse_args(argv)
    run = read_run(args.recording)
    compose(run, args.out, 'The live view of betty draw --view, drawn here from the run\'s '
            'recording with the live view\'s own functions (a rendering, not a Foxglove '
            'screenshot)')
    print(f'wrote {pathlib.Path(args.out)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
