"""`betty`: the command line of the main job.

    betty draw [IMAGE|FOLDER] [--out DIR] [--face N] [--style S] [--detail D] [--plan-only]
               [--robot --port PORT] [--protocol full10|paper8] [--use-running NODES]
               [--view [--view-port 8765]]   (draw, drum, track: live view in Foxglove)
    betty track [PHOTO] [--out DIR] [--duration-s S] [--rate-hz HZ]   (visual servoing)
    betty drum PATTERN [--out DIR] [--robot --port PORT]   (drumming, paper 4.4)
    betty replay RUN.mcap [--rate R] [--draw --out DIR]     (a recording played back)
    betty jog [--step-rad RAD]   (keys move the joints of the twin or robot already running)
"""
import argparse
import sys

from betty_bringup import jog
from betty_bringup import report
from betty_bringup import track_analysis


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog='betty', description='Betty, the portrait robot')
    sub = parser.add_subparsers(dest='command', required=True)
    draw = sub.add_parser('draw', help='draw a portrait from a photo (default: the bundled one)')
    draw.add_argument('image', nargs='?',
                      help='photo to draw (default: bundled face photo), or a folder: each of '
                           'its photos in name order into OUT/<name>/, then OUT/summary.json '
                           'and OUT/contact_sheet.png')
    draw.add_argument('--face', type=_whole_number, default=1, metavar='N',
                      help='draw the N-th face of the photo, largest first (default 1); '
                           'faces.png numbers them')
    draw.add_argument('--camera', metavar='DEVICE|twin',
                      help='draw from a camera stream: an OpenCV camera index (0) or a video '
                           "file, or 'twin' (the twin's head camera looking at IMAGE on the "
                           'sitter board); a face in 3 checks 1 s apart triggers a drawing')
    draw.add_argument('--count', type=_whole_number, default=1, metavar='N',
                      help='--camera: drawings to make, one after the other (default 1)')
    draw.add_argument('--trigger-timeout-s', type=float, default=60.0,
                      dest='trigger_timeout_s',
                      help='--camera: no trigger this long = exit 3 (no face seen)')
    draw.add_argument('--plan-only', action='store_true', dest='plan_only',
                      help='vision and planning only: faces.png, edges.png, plan.svg and '
                           'report.json with estimated_robot_time_s; nothing moves')
    draw.add_argument('--out', default='out', help='output folder (default: out)')
    draw.add_argument('--use-running', type=_node_list, default=(), dest='use_running',
                      metavar='NODE[,NODE]',
                      help='use these nodes already running elsewhere on the network instead '
                           'of starting them (e.g. sim_node or bridge_node on the robot\'s '
                           'computer); the job then joins ROS_DOMAIN_ID (or --ros-domain-id) '
                           'instead of a domain of its own. Nodes: ' + ', '.join(RUNNABLE))
    draw.add_argument('--robot', action='store_true',
                      help='draw on the real robot through bridge_node instead of the twin')
    draw.add_argument('--port', help='serial port of the CM-2+ (with --robot)')
    draw.add_argument('--protocol', choices=('full10', 'paper8'), default='full10',
                      help='SYNC_WRITE resolution on the link (default full10)')
    draw.add_argument('--style', choices=('lines', 'sketch', 'dots'), default='lines',
                      help="lines (default), sketch (lines and hatched tone) or dots (the "
                           "paper's pixel reduction, Fig. 11)")
    draw.add_argument('--detail', choices=('low', 'medium', 'high'), default='medium',
                      help='level of detail of the line art (default: medium)')
    draw.add_argument('--px-per-mm', type=float, default=4.0, dest='px_per_mm',
                      help='raster resolution of the fidelity metrics')
    draw.add_argument('--start-timeout-s', type=float, default=60.0)
    draw.add_argument('--discovery-settle-s', type=float, default=1.5,
                      help='wait after every endpoint is seen, before sending the photo')
    draw.add_argument('--execute-timeout-s', type=float, default=0.0,
                      help='0 = from the trajectory length')
    draw.add_argument('--link-timeout-s', type=float, default=5.0,
                      help='robot link down this long = exit 4')
    add_track_parser(sub)
    add_drum_parser(sub)
    for job_parser in sub.choices.values():
        add_domain_argument(job_parser)
        job_parser.add_argument('--no-record', action='store_false', dest='record',
                                help='do not write OUT/run.mcap (the recording of every topic)')
        job_parser.add_argument('--record-image-rate-hz', type=float, default=2.0,
                                dest='record_image_rate_hz',
                                help='images in the recording, per topic (0: every one)')
    jog.add_parser(sub)                 # joins a running graph: its own --ros-domain-id
    add_replay_parser(sub)
    for name in ('draw', 'drum', 'track'):          # the twin's jobs: sim_node viewer:=true
        sub.choices[name].add_argument('--viewer', action='store_true',
                                       help="MuJoCo's viewer on the twin (needs a display)")
        sub.choices[name].add_argument(
            '--view', action='store_true',
            help='live view: a Foxglove WebSocket server on ws://localhost:PORT (robot, '
                 'photo, line art, plan, ink, diagnostics) for the Foxglove app')
        sub.choices[name].add_argument('--view-port', type=_port, default=8765,
                                       dest='view_port', metavar='PORT',
                                       help='--view: the TCP port on localhost (default 8765)')
    return parser


RUNNABLE = ('face_edge_node', 'path_planner_node', 'ik_node', 'sim_node', 'bridge_node')


def _node_list(text: str) -> tuple:
    names = tuple(n.strip() for n in text.split(',') if n.strip())
    unknown = [n for n in names if n not in RUNNABLE]
    if unknown or not names:
        raise argparse.ArgumentTypeError(f'nodes of the drawing graph: {", ".join(RUNNABLE)}; '
                                         f'got {text!r}')
    return names


def _port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 1 <= value <= 65535:
        raise argparse.ArgumentTypeError(f'a TCP port 1..65535, got {text!r}')
    return value


def _whole_number(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = 0
    if value < 1:
        raise argparse.ArgumentTypeError(f'must be a whole number >= 1, got {text!r}')
    return value


def add_drum_parser(sub) -> None:
    p = sub.add_parser('drum', help='play a drum pattern (.h2song or text grid) on the twin')
    p.add_argument('pattern', help='pattern file: Hydrogen .h2song or a text grid')
    p.add_argument('--out', default='out_drum', help='output folder (default: out_drum)')
    p.add_argument('--robot', action='store_true',
                   help='play on the real robot through bridge_node instead of the twin')
    p.add_argument('--port', help='serial port of the CM-2+ (with --robot)')
    p.add_argument('--real-time-factor', type=float, default=0.0, dest='real_time_factor',
                   help='twin pace: 1 = wall clock, 0 = as fast as possible (default)')
    p.add_argument('--start-timeout-s', type=float, default=60.0, dest='start_timeout_s')
    p.add_argument('--discovery-settle-s', type=float, default=1.5, dest='discovery_settle_s')
    p.add_argument('--execute-timeout-s', type=float, default=0.0, dest='execute_timeout_s',
                   help='0 = from the pattern length')


def add_replay_parser(sub) -> None:
    p = sub.add_parser('replay', help='publish a recording (run.mcap) again, or --draw its '
                                      'trajectory on a fresh twin')
    p.add_argument('recording', help='an MCAP recording of a job (OUT/run.mcap)')
    p.add_argument('--rate', type=float, default=1.0,
                   help='pace: 1 = as recorded, 2 = twice as fast (default 1)')
    p.add_argument('--delay-s', type=float, default=1.0, dest='delay_s',
                   help='wait this long before the first message, for readers to match '
                        '(default 1)')
    p.add_argument('--draw', action='store_true',
                   help='send its last trajectory to a fresh twin and draw it again')
    p.add_argument('--out', default='out_replay', help='--draw: output folder')
    p.add_argument('--execute-timeout-s', type=float, default=600.0, dest='execute_timeout_s')
    add_domain_argument(p)


def add_track_parser(sub) -> None:
    p = sub.add_parser('track', help='the head keeps a moving face in view (on the twin)')
    p.add_argument('photo', nargs='?', help='photo on the sitter board (default: bundled face)')
    p.add_argument('--out', default='out_track', help='output folder (default: out_track)')
    p.add_argument('--duration-s', type=float, default=20.0, dest='duration_s',
                   help='sim time to track for [s]')
    p.add_argument('--rate-hz', type=float, default=15.0, dest='rate_hz',
                   help='head camera frame rate, sim time [Hz]')
    p.add_argument('--gain-per-s', type=float, default=3.0, dest='gain_per_s')
    p.add_argument('--deadband-frac', type=float, default=0.02, dest='deadband_frac')
    p.add_argument('--max-rate-rad-s', type=float, default=1.0, dest='max_rate_rad_s')
    p.add_argument('--lost-timeout-s', type=float, default=2.0, dest='lost_timeout_s')
    p.add_argument('--bound', type=float, default=track_analysis.SETTLE_BAND,
                   help='settled = centre error below this fraction of the image width')
    p.add_argument('--start-timeout-s', type=float, default=60.0, dest='start_timeout_s')


# what each job writes, named on success (and for track also when no face was seen)
def _draw_wrote(args) -> str:
    import pathlib
    if args.image and pathlib.Path(args.image).is_dir():
        return 'summary.json contact_sheet.png and a folder per photo'
    if args.plan_only:
        return 'faces.png edges.png subject.png plan.svg report.json'
    if args.camera and args.count > 1:
        return 'report.json and a folder per drawing (1/, 2/, ...)'
    return ('faces.png edges.png subject.png plan.svg drawing.png '
            + ('' if args.robot else 'render.png head_camera.png ') + 'report.json')


WROTE = {'draw': _draw_wrote,
         'track': lambda args: 'contact_sheet.png track_plot.png track.json',
         'drum': lambda args: 'hits.json timing.png hits.wav',
         'replay': lambda args: 'drawing.png render.png report.json' if args.draw else ''}


def add_domain_argument(parser) -> None:
    parser.add_argument('--ros-domain-id', type=int, default=None, dest='ros_domain_id',
                        choices=range(0, 233), metavar='N',
                        help='ROS domain of the job\'s graph (default: a free one of its own, '
                             'so that jobs running at once never see each other)')


def main(argv=None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return report.EXIT_BAD_ARGUMENTS if exc.code else 0
    name = args.command
    if getattr(args, 'robot', False) and not args.port and \
            'bridge_node' not in (getattr(args, 'use_running', ()) or ()):
        print(f'betty {name}: --robot needs --port (e.g. --port /dev/ttyUSB0)', file=sys.stderr)
        return report.EXIT_BAD_ARGUMENTS
    import importlib
    code, reason = importlib.import_module(f'betty_bringup.{name}').run(args)
    print(f'betty {name}: exit {code}: {reason}', file=sys.stderr)
    if name in WROTE and WROTE[name](args) and (code == report.EXIT_DONE
                          or (name == 'track' and code == report.EXIT_NOTHING)):
        print(f'betty {name}: wrote {args.out}/' + WROTE[name](args),
              file=sys.stderr)
    return code


if __name__ == '__main__':
    sys.exit(main())
