keystone-tool(1)

# NAME

keystone-tool - offline utilities of the keystone-correction daemon

# SYNOPSIS

*keystone-tool* _COMMAND_ [_ARGS_]

*keystone-tool* *--version* | *--help*

# DESCRIPTION

*keystone-tool* runs the pieces of *keystoned*(8) on files, without a camera
or a display: it makes simulated scenes, runs the simulated rig in a closed
loop, scores a tracking trace against the simulator's truth, and applies the
renderer's warp to an image.

# COMMANDS

*sim* *--scenario* _NAME_ *--out* _DIR_ [*--size* _WxH_] [*--frames* _N_] [*--noise* _S_] [*--seed* _N_]
	Write a simulated replay scene into _DIR_ (calibration.yml, scene.yml,
	frames/, truth.jsonl) from the virtual projector-camera rig.
	*--scenario* names the motion (*keystone-tool sim --list* lists them),
	*--size* the camera image (16..8192 each way), *--frames* the length
	(default: the scenario's), *--noise* the camera noise in grey levels
	(0..100), *--seed* the random seed.

*demo* [*--out* _DIR_] [*--scenario* _NAME_] [*--frames* _N_]
	Run the daemon's pipeline in a closed loop on the simulated rig and
	write a contact sheet of the corrected picture into _DIR_.

*evaluate* *--scene* _DIR_ *--trace* _FILE_ [*--skip* _N_] [*--per-frame*]
	Score a trace written by *keystoned --replay* _DIR_ *--trace* _FILE_
	against the scene's truth.jsonl: plane and corner errors, skipping the
	first _N_ frames; *--per-frame* prints every frame's errors.

*warp* *--in* _IMG_ (*--homography* _h0,...,h8_ *--size* _WxH_ | *--map* _MAP.yml_) [*--renderer* gl|cpu] (*--out* _OUT.png_ | *--bench* _N_ [*--json*])
	Warp an image as the renderer does, headless. *--homography* gives the
	3x3 matrix (row-major) that maps input pixels to output pixels, with
	the output *--size*; *--map* instead reads a per-pixel map (map_x,
	map_y). *--renderer* picks GL (EGL, GLES 2) or the CPU (OpenCV);
	sampling is bilinear. *--out* writes the result; *--bench* _N_ warps
	_N_ times and prints the time per frame, as JSON with *--json*.

# OPTIONS

*--version*
	Print the version and exit.

*--help*, *-h*
	Print the commands and exit.

# EXIT STATUS

0 on success, 1 on an error (one line on standard error naming the file or
option and the reason), 2 on a usage error.

# SEE ALSO

*keystoned*(8), *keystonectl*(1)
