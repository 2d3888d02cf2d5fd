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

*sim* *--scenario* _NAME_ *--out* _DIR_ [*--size* _WxH_] [*--frames* _N_] [*--noise* _S_] [*--seed* _N_] [*--effects* _LIST_]
	Write a simulated replay scene into _DIR_ (calibration.yml, scene.yml,
	frames/, truth.jsonl) from the virtual projector-camera rig.
	*--scenario* names the motion (*keystone-tool sim --list* lists them),
	*--size* the camera image (16..8192 each way), *--frames* the length
	(default: the scenario's), *--noise* the camera noise in grey levels
	(0..100), *--seed* the random seed. *--effects* turns on the
	simulator's camera, projector and room effects and sets its geometry,
	as _name[=value],..._ (*keystone-tool sim --help* lists them: sensor and
	ISP, JPEG, rolling shutter, DLP colour sequence, room light, lens,
	distance and angles; *knock_yaw*, *knock_pitch*, *knock_roll* (degrees)
	and *knock_x*, *knock_y*, *knock_z* (mm): the camera knocked on its
	mount since calibration, so that _calibration.yml_ holds the board's
	pair and the frames show the knocked one).

*envelope* [*--out* _DIR_] [*--quick*] [*--frames* _N_] [*--jobs* _N_] [*--only* _TEXT_] [*--effects* _SPEC_ [*--scenario* _NAME_]] [*--trace* _FILE_]
	Sweep the planar tracker over its operating envelope, one knob at a
	time from a nominal point plus combined worst cases and cells outside
	the promise, and write envelope.md, .csv, .json and .png into _DIR_.
	*--quick* runs a few frames a cell, *--frames* sets the frames a cell,
	*--jobs* the cells run at once, *--only* runs just the cells whose
	label or effects contain _TEXT_, *--effects* one cell of the given
	effects (as *sim --effects*) on *--scenario* (default hold).
	*--trace* writes one JSON line per frame of every cell to _FILE_
	(state, corner and angle error against the truth, sides seen).

*detect-checkerboard* _IMAGE_ *--inner* _COLSxROWS_ [*--json*] [*--draw* _OUT.png_]
	Find the checkerboard's inner corners in _IMAGE_ and label them,
	row-major from the top-left inner corner as the camera sees it.
	*--inner* is the count of inner corners; *--json* prints {"found",
	"corners", "ms"}; *--draw* writes the corners, labels and mesh.

*fit-surface* *--capture* _IMG_ *--inner* _COLSxROWS_ *--proj-corners* _FILE.json_ *--projector* _WxH_ *--content* _WxH_ *--out* _MAP.yml_ [*--draw* _OUT.png_] [*--extend*]
	Fit the camera-projector mapping of a non-planar surface from a
	photograph (*--capture*) of the projected checkerboard whose inner
	corners in projector pixels are in *--proj-corners*, choose the
	largest rectangle of the *--content* aspect the viewer sees, and write
	the warp map (map_x, map_y at the *--projector* size, target_rect) to
	*--out* atomically. *--draw* writes the mesh, coverage and rectangle.
	The rectangle and the map keep inside the corner grid unless
	*--extend* is given: then they reach up to one square beyond it (at
	most to the projector image's edge) where a fit without the grid's
	outer ring predicts that ring within 0.5 camera px RMS and 1 px at
	worst, as *[surface] extend* does in the daemon; the printed object
	adds extended_px, ring_rms_camera_px, ring_max_camera_px and, when it
	does not extend, not_extended with the reason.

*surface-sheet* *--before* _OUT.png_ *--after* _OUT.png_ *--pair* _OUT0.png_,_OUT1.png_ [*--pair-map* _MAP.yml_] [*--out* _DIR_]
	The contact sheet of *make demo-surface*: what the simulated viewer
	camera sees of the daemon's outputs (its snapshots) on the rig's
	concave screens, side by side: before calibration, after it, and two
	projectors blended (their two outputs). With *--pair-map* (the first
	projector's stored map) it draws the target rectangle and prints how
	far the columns' luminance there strays from their median. Writes
	_DIR_/surface-sheet.png (default demo-out).

*calibrate-camera* _IMAGE_... *--inner* _COLSxROWS_ *--square* _METRES_ *--out* _FILE.yml_ [*--json*]
	Calibrate the camera's intrinsics from photographs of a printed
	checkerboard with *--inner* inner corners and squares of *--square*
	metres; images that do not fit are dropped with a message. The camera
	keys of the calibration file *--out* are written atomically, its other
	keys kept. *--json* prints {"rms_px", "camera_matrix",
	"camera_distortion", "images_used", "images_rejected"}.

*calibrate-procam* *--captures* _DIR_ *--out* _FILE.yml_ [*--method* crosses|graycode] [*--json*]
	Solve again, offline, a projector-camera calibration session that
	*keystonectl calibrate projector --record* _DIR_ recorded (_DIR_/procam.yml:
	the card, the cross grid, the camera's keys; _DIR_/pose_PP_FF.png: each
	pose's frames), as the daemon solves it, and write the pair to
	_FILE.yml_ atomically. A Gray code session over a printed board
	(_DIR_/procam.yml with *method: graycode*, the board, the code and the
	camera's keys; *compare-procam --record* writes one) is solved by the
	structured-light method: each corner carried into the projector by a
	local homography, *calibrateCamera* and *stereoCalibrate*, a joint
	refinement. *--method*, when given, must be the method the session
	recorded. *--json* prints {"method", "poses", "points", "held_out",
	"held_out_mean_px", "held_out_max_px", "projector_matrix", "R", "t"}
	and "outliers", "dropped_poses" (poses that fit far worse than the
	others, left out), "fit_rms_camera_px" (crosses) or "fit_rms_px" (Gray
	code).

*compare-procam* [*--camera* _WxH_] [*--poses* _N_] [*--noise* _SIGMA_] [*--seed* _S_] [*--board* _COLSxROWS_ *--square* _M_] [*--tremor*] [*--record* _DIR_] [*--json*]
	The projector-camera calibration's two methods on the same simulated
	poses: the rig of the *card* scenario, the first _N_ (3-12, default
	12) of its card placements, a plain card with seed 000's crosses and a
	printed board (default 9x6 inner corners of 0.04 m) with the Gray code,
	the same sensor noise (_SIGMA_ grey levels, default 2), blur and
	defocus; each solved as *calibrate-procam* solves it and compared with
	the rig's truth (back-projection of 2000 projector pixels at 0.8-3 m,
	R and t errors). The target is at rest while a pose's patterns play;
	*--tremor* holds it by hand (the session's tremor, each pattern shown
	for 0.1 s). *--record* _DIR_ writes both sessions (_DIR_/crosses,
	_DIR_/graycode) as *calibrate-procam* reads them. Prints a table, or
	with *--json* one object per method.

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
