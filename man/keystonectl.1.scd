keystonectl(1)

# NAME

keystonectl - control the keystone-correction daemon

# SYNOPSIS

*keystonectl* [*--socket* _PATH_] [*--json*] [*--timeout* _SECONDS_] _COMMAND_ [_ARGS_]

*keystonectl* *--version* | *--help*

# DESCRIPTION

*keystonectl* sends one request to *keystoned*(8) over its control socket
and prints the reply, readable by a person by default and as the daemon's own
JSON object with *--json*. The socket belongs to the group *keystone*: add a
user to it to let them control the daemon.

# OPTIONS

*--socket* _PATH_
	The daemon's control socket. Default: _/run/keystoned/control.sock_.

*--json*
	Print the daemon's reply (and, for *subscribe*, each event) as one JSON
	object a line.

*--timeout* _SECONDS_
	How long to wait for the reply; 0 waits for ever. Default: 10 (120 for
	*calibrate surface*, for ever for *calibrate projector* and *calibrate
	camera*).

*--retry* _SECONDS_
	How long a refused connection or a *busy* reply (nothing was done) is
	tried again, backing off 25 to 400 ms. Default: 2.

*--count* _N_
	With *subscribe*: stop after _N_ events.

*--version*
	Print the version and exit.

*--help*, *-h*
	Print a summary of the commands and exit.

# COMMANDS

*status*
	The daemon's version, state (*searching*, *tracking*, *paused*,
	*surface*, or *no_camera* while the camera is unplugged or not there
	yet), frame rate, frames processed and dropped, the camera and display
	in use, the content (for a capture device its frames, and why it was
	lost if it was), whether a calibration is loaded, and when tracking the
	wall's plane and the pre-warp homography. With a calibration, whether it still
	fits what the tracker sees: *calibration* is *ok* or *suspect*, and
	*calibration_check* holds the camera's estimated turn (*turn_deg*, about
	its x right, y down and z forward axes) and shift (*shift_mm*, across
	the baseline) against the file, their standard deviations, the frames
	it covers (the last 30 s of tracking) and the test statistic *chi2*.
	*suspect* means a turn of at least 0.1 degree or a shift of at least
	2 mm that the frames show with chi2 >= 30 (5 degrees of freedom), over
	at least 60 frames. *broken_frame* is *true* while the green frame
	runs over the edge of the wall onto a surface behind it (on at least 4
	of the last 8 frames): no one plane is right for it, so it neither
	locks nor drives the picture; move the projector so that the whole
	frame is on the wall.

*pause*, *resume*
	Hold the current correction on the projector, or track again.

*recalibrate*
	Forget the current lock and search for the green frame again.

*content pattern* _NAME_
	Show a test pattern: *checkerboard*, *grid*, *bars*, *white* or *black*.

*content image* _PATH_, *content video* _PATH_
	Show an image or a video file, read by the daemon.

*content capture* _DEVICE_
	Show what a V4L2 capture device receives (an HDMI-to-CSI bridge or a USB
	HDMI grabber: another machine's output, corrected like any content),
	live, at the size the device is set to, fitted to the content size.
	keystonectl opens _DEVICE_ read-write with your rights and passes it to
	the daemon, so you need access to it (the *video* group); a file that is
	not a V4L2 capture device is refused with the reason. Frames reach the
	projector without a copy where the display's GPU can share buffers with
	the device (its exported buffers, else buffers of the GPU the device
	writes into), else converted and copied; *status* names the path and
	why the better ones were refused. When the device
	goes away (unplugged), the last frame stays on the projector and
	*status* says it was lost; choose content again to go on.

*snapshot* _DIR_
	Save the current camera frame and projector output as _camera.png_ and
	_output.png_ into _DIR_; with two projectors the second's output as
	_output.1.png_.

*record start* _DIR_, *record stop*
	Record the camera frames into a replay directory (see *keystoned*(8),
	*--replay*), or stop recording.

*subscribe* [*--count* _N_]
	Print state changes and once a second the frame rate and frame counts,
	until interrupted or _N_ events have arrived.

*mode* *planar*|*surface*
	Correct for a flat wall (the tracker, the green frame) or by the stored
	surface map (curved screens). Surface mode is refused while there is no
	usable map.

*calibrate surface* [*--camera* _DEVICE_ | *--image* _FILE_] [*--inner* _COLS_x_ROWS_]
	Project the checkerboard, fit the viewer camera's photograph of it,
	store the surface map and switch to surface mode. The photograph comes
	from _DEVICE_, a camera where the audience is that the daemon opens for
	it (a V4L2 node, /dev/video_N_ or /dev/v4l/..., or a libcamera camera
	id; asked for at 1024x768, the last frame after a second of
	auto-exposure), or from _FILE_ (opened with your rights and passed to
	the daemon); the simulated rig renders one without either. With two
	projectors (*projectors* = 2 in *keystoned.conf*(5)) each shows the
	board in turn and is photographed alone, so *--image* is refused
	there. A failure says why and keeps the previous map. _--inner_
	overrides the configured board.

*calibrate surface* *--triangulate* [*--viewer-distance* _M_] [*--inner* _COLS_x_ROWS_]
	Without a camera where the audience is: project the checkerboard and
	take the board's own camera frame of it; with the calibrated camera and
	projector (_calibration.yml_, *calibrate projector*) each corner is
	triangulated on the surface, and the map is fitted for a virtual viewer
	on the surface's axis (the normal of the corners' best plane, through
	their centre) _M_ metres out (default: *viewer_distance* in
	*keystoned.conf*(5), 2.5). Right where the audience sits roughly in
	front of the screen; off that axis only a viewer camera knows what they
	see. The reply and *status* say "view": "triangulated" and how far apart
	the camera's and projector's rays passed at the corners (_rms_gap_mm_);
	rays more than 10 mm apart RMS mean the calibration no longer fits the
	board, and the calibration fails. One projector only. A failure keeps
	the previous map.

*calibrate projector* *--inner* _COLS_x_ROWS_ *--square* _METRES_ [*--method* graycode] [*--record* _DIR_]
	Calibrate the projector against the camera (the pair of
	_calibration.yml_) with a printed checkerboard of _COLS_ x _ROWS_
	inner corners and squares of _METRES_ (e.g. *--inner* 7x5 *--square*
	0.055), glued flat to card, the camera's intrinsics being known
	(*calibrate camera*). The default method: the more accurate of the two
	(Moreno and Taubin's, the README compares them). The projector shows
	white; hold the board in the light, in front of a darker background,
	and keep it still: when the board has stayed put at a pose unlike
	those taken, the projector plays a Gray code and phase-shift sequence
	onto it (36 frames, each shown for *calibration.settle_frames* + 1
	camera frames: rest the board on something) and shows white again to
	check it did not move ("the board moved while the patterns played").
	Then move to a new pose. keystonectl prints the daemon's guidance as
	it comes ("pose 3 taken (35 corners); next: move the board to a new
	pose (tilt the board: top edge nearer)"; "only 9 corners of the board
	in the light"). It wants the board turned each way, near and far, and
	decoded corners in every quarter of the picture; it finishes after 8
	poses that cover these, or 12. Each pose is decoded as it is taken,
	the pair solved (calibrateCamera and stereoCalibrate on the corners
	carried into the projector by local homographies, then a joint
	refinement), the back-projection error of corners held out of the fit
	reported, _calibration.yml_ written atomically (its other keys kept),
	and the daemon tracks with it. A result worse than
	*calibration.max_error_px* is refused and the file kept. Without
	*--timeout* keystonectl waits as long as it takes. *--record* _DIR_
	(opened with your rights, created when missing) keeps every pose's
	frames there, for *keystone-tool calibrate-procam --method graycode*.

*calibrate projector* *--card* _W_x_H_ [*--method* crosses] [*--record* _DIR_]
	The other method (seed 000's, implied by *--card*): calibrate the
	projector against the camera with a plain white card of _W_ x _H_ metres (e.g.
	0.42x0.297 for A3), the camera's intrinsics being known. The projector
	shows white; hold the card in the light, in front of a darker
	background, and keep it still: when the card has stayed put at a pose
	unlike those taken, the projector flashes the coded crosses onto it
	(about ten frames) and the pose is taken. Then move to a new pose.
	keystonectl prints the daemon's guidance as it comes ("pose 3 taken
	(41 crosses); next: move the card to a new pose (turn the card: left
	edge nearer)"; "the card moved while the crosses were shown"). It wants
	the card turned each way, near and far, and crosses in every quarter
	of the picture; it finishes after 8 poses that cover these, or 12.
	The daemon then solves (a bundle adjustment of the projector and the
	card poses), reports the back-projection error of crosses held out of
	the fit, writes _calibration.yml_ atomically (its other keys kept)
	and tracks with it. A
	result worse than *calibration.max_error_px* is refused and the file
	kept. Without *--timeout* keystonectl waits as long as it takes.
	*--record* _DIR_ (opened with your rights, created when missing) keeps
	the session's frames there, for *keystone-tool calibrate-procam*.

*calibrate camera* *--inner* _COLS_x_ROWS_ *--square* _METRES_ [*--record* _DIR_]
	Measure the camera's intrinsics (focal lengths, centre, lens
	distortion) with a printed checkerboard of _COLS_ x _ROWS_ inner
	corners and squares of _METRES_ (e.g. *--inner* 9x6 *--square* 0.025),
	glued flat to card. The projector goes dark; hold the whole board in
	front of the camera and keep it still: when the board has stayed put
	for a few frames at a pose unlike those taken, the view is taken. Then
	move to a new pose. keystonectl prints the daemon's guidance as it
	comes ("view 4 taken (turned -24 deg left-right, 11 up-down, 9% of the
	view); next: move the board to a new pose (tilt left: the board's left
	edge nearer)"). It wants the board turned each way by about 20
	degrees, near (over a fifth of the view) and far, and corners of the
	board in every part of the view, its corners above all ("corners of
	the view not covered: top left"); it finishes after 10 views that
	cover these, or 20. The daemon then solves with OpenCV's
	calibrateCamera (the views that do not fit dropped, as
	*keystone-tool calibrate-camera* does), writes the camera's keys of
	_calibration.yml_ atomically, keeping the projector's, and tracks with
	the new intrinsics. A result whose RMS reprojection error is above
	*calibration.max_error_px* is refused and the file kept. A projector
	calibration made with the old intrinsics is kept too: run *calibrate
	projector* after it. *--record* _DIR_ (opened with your rights,
	created when missing) keeps the views there as board-NN.png, for
	*keystone-tool calibrate-camera*.

*calibrate abort*
	Stop a running live calibration (*calibrate projector*, *calibrate
	camera*) or surface calibration (*calibrate surface*, while it waits
	for the photograph, the viewer camera or the board camera's frame, or
	detects the board); the calibration in use and its file, or the
	surface map in use and its file, are kept, and the waiting *calibrate*
	command ends with an error that says it was aborted. Refused while a
	projector session is being solved or a surface map is being fitted
	and stored (a moment).

*calibrate refine*
	Re-estimate R and t of the projector-camera pair from the tracked
	frames: a bundle adjustment over the pair's extrinsics and the wall
	planes of up to 48 kept wall poses, each with its green frame's
	sub-pixel edge points. Prints the edge residual before (each plane
	fitted with the old R, t) and after, and the camera's turn and shift it
	applied. _calibration.yml_ gets the new R and t, written atomically,
	every other key kept as it was (the old file stays on a failure), and
	tracking resumes with them. Once the tracker has new poses the daemon
	takes a second round by itself (the first round's edge points were
	located around the stale calibration's prediction, which keeps part of
	the error in them; *subscribe* shows it as a *calibration* event with
	*round* 2). Refused, with the reason, when fewer than 16 wall poses are
	kept or they are too alike to fix R and t: move the projector over the
	wall while it tracks. The turn along the baseline's own direction is
	seen; a shift along the baseline is not (it scales the whole scene,
	which the correction does not depend on), and the baseline's length is
	kept.

# EXIT STATUS

*0*
	The daemon replied ok.

*1*
	The daemon replied with an error (printed as _code_: _message_).

*2*
	Usage error.

*3*
	Cannot connect to the socket, or the connection broke before a reply.

# EXAMPLES

	keystonectl status++
	keystonectl content pattern grid++
	keystonectl --json subscribe --count 5

# SEE ALSO

*keystoned*(8), *keystone-tool*(1), *keystoned.conf*(5)
