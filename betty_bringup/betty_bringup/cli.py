"""`betty`: the command line of the main job (`betty draw`)."""
import argparse
import sys


def main(argv=None):
    parser = argparse.ArgumentParser(prog='betty', description='Betty, the portrait robot')
    sub = parser.add_subparsers(dest='command', required=True)
    draw = sub.add_parser('draw', help='draw a portrait from a photo')
    draw.add_argument('image', nargs='?')
    draw.add_argument('--out', default='out')
    args = parser.parse_args(argv)
    print(f'betty {args.command}: not built yet', file=sys.stderr)
    return 1


if __name__ == '__main__':
    sys.exit(main())
