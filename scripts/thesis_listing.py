#!/usr/bin/python3
"""The appendix code listing of Chen's 2018 NTNU thesis, made runnable as a
speed baseline (issue 20), with a headless benchmark driver.

    /usr/bin/python3 scripts/thesis_listing.py VIDEO [--frames N] [--threads T]

Everything between the LISTING markers is the thesis's listing as printed,
with its indentation restored. Each change from the printed text is marked
`# listing fix:`; its logic errors are kept on purpose (see
../docs/thesis-listing.md and shared/notes/thesis-code.md). Needs Python 3
with OpenCV (Debian: `apt-get install python3-opencv`, run with
/usr/bin/python3). mahotas is used for Otsu when it can be imported, else an
exact port of mahotas.thresholding.otsu below.
"""
import argparse
import contextlib
import json
import os
import sys
import time

import cv2
import numpy as np

# listing fix: headless; the listing shows its stages with cv2.imshow.
cv2.imshow = lambda *args, **kwargs: None
cv2.waitKey = lambda *args, **kwargs: -1  # listing fix: headless

try:
    import mahotas  # the listing's Otsu (LabelDetect)

    OTSU = "mahotas " + mahotas.__version__
except ImportError:  # listing fix: no mahotas: an exact port of its otsu()

    class _Thresholding:
        @staticmethod
        def otsu(img, ignore_zeros=False):
            """mahotas.thresholding.otsu (fullhistogram + _histogram.otsu):
            the T that maximises nB * nO * (muB - muO)^2, class B = [0, T],
            the first such T on ties."""
            hist = np.bincount(img.ravel()).astype(np.float64)
            if ignore_zeros:
                hist[0] = 0
            n = len(hist)
            if n <= 1 or hist[1:].sum() == 0:
                return 0
            levels = np.arange(n, dtype=np.float64)
            nB = np.cumsum(hist)
            nO = nB[-1] - nB
            sB = np.cumsum(levels * hist)
            with np.errstate(divide="ignore", invalid="ignore"):
                muB = sB / nB
                muO = (sB[-1] - sB) / nO
            muB[0] = 0.0
            score = nB * nO * (muB - muO) ** 2
            score[nB == 0] = 0.0
            empty = np.nonzero(nO[1:] == 0)[0]
            if len(empty):  # mahotas stops at the first T with nothing above
                score[1 + empty[0]:] = -1.0
            return int(np.argmax(score))

    class _Mahotas:
        thresholding = _Thresholding()

    mahotas = _Mahotas()
    OTSU = "numpy port of mahotas.thresholding.otsu"


# ---------------------------------------------------------------- LISTING --

def image_preprocessing(frame):
    HSVframe = cv2.cvtColor(frame, cv2.COLOR_BGR2HSV)
    chans = cv2.split(HSVframe)#
    grayframe = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    (r,c,k)= frame.shape
    return chans,grayframe,r,c


def label_remove_ll(chans,m,n,imshow = 0):
    # yellow label & white label
    im_yellow = cv2.subtract(chans[1],chans[0])
    im_white = cv2.subtract(chans[2],chans[1])
    # all label
    ma = cv2.add(im_yellow,im_white)
    (ret,th_ma) = cv2.threshold(ma,200,255,cv2.THRESH_BINARY)
    # expand label area
    erode_kernel = cv2.getStructuringElement(cv2.MORPH_RECT,
    (80,80))
    mask = cv2.dilate(th_ma,erode_kernel)
    # frame surrounding
    # (m,n) = mask.shape
    cv2.rectangle(mask, (0,10),(n,0),(255,255,255),-1)
    cv2.rectangle(mask, (0,m),(n,m-10),(255,255,255),-1)
    cv2.rectangle(mask, (0,m),(10,0),(255,255,255),-1)
    cv2.rectangle(mask, (n-10,m),(n,0),(255,255,255),-1)
    label_mask = cv2.bitwise_not(mask)
    return label_mask


def dual_canny_hough(chans ,mask ,imshow = 1):  # listing fix: `def` was missing
    Xvs = cv2.subtract(chans[2],chans[1])
    imagevs = cv2.GaussianBlur(Xvs,(15,15),0)
    imagevs = cv2.Canny(imagevs, 3, 40)
    imagevs = cv2.bitwise_and(imagevs, imagevs,
    mask = mask)
    lines = cv2.HoughLines(imagevs,1,np.pi/180,60)
    if (imshow == 1):
        cv2.imshow("1 Enhanced grayscale",Xvs)
        cv2.imshow("2 Canny",imagevs)
        cv2.imshow("3 Canny remove",imagevs)
    if lines is not None:
        return lines


def lineclass(lines):
    l = [[[0,0]]]  # listing fix: was [[0,0]]; l[0][0][0] below needs a group of lines
    l[0][0][0] = lines[0][0][0]
    l[0][0][1] = lines[0][0][1]
    for i in range(len(lines)):
        cond = 0
        conds = 0
        for lei in l:
            if (cond == 2222):
                continue
            for line in lei:
                if (cond == 1111):
                    continue
                else:
                    t_lines = lines[i][0][1]
                    t_l = line[1]
                    r_lines = lines[i][0][0]
                    r_l = line[0]
                    theta_d = abs(t_lines-t_l)
                    if (theta_d <=0.25) or (2.89 <=theta_d <=3.39):  # listing fix: typeset line break joined
                        rho_d = abs(r_lines-r_l)  # listing fix: typeset line break joined
                        if (rho_d <=40):
                            line[0] = 0.5*(r_lines+r_l)  # listing fix: typeset line break joined
                            line[1] = 0.5*(t_lines+t_l)  # listing fix: typeset line break joined
                            cond = 1111
                        else:
                            cond = 2222
                    else:
                        conds = 3333
            if (cond == 2222):
                lei.append([lines[i][0][0],lines[i][0][1]])
        if (cond == 0):
            if (conds == 3333):
                l.append([[lines[i][0][0],lines[i][0][1]]])  # listing fix: was `...[1]])]`
    return l


def lgcore_HoughLineCalculation(cos , sin , theta , rho):
    x0 = cos*rho
    y0 = sin*rho
    x1 = int(x0 + 100000*(-sin))
    y1 = int(y0 + 100000*(cos))
    x2 = int(x0 - 100000*(-sin))
    y2 = int(y0 - 100000*(cos))
    return x1,y1,x2,y2


def lgcore(l,origin ,r,c,imshow = 1,linelist = [0,0,0,0,0,0,0,0,0,0]):
    yaw_l = [1,0,0,0,0,0,0,0]
    yaw_r = [1,0,0,0,0,0,0,0]
    ytransl = [0.707,(0,0),(0,0),(0,0),0,0]
    for lei in range(len(l)):
        theta = l[lei][0][1]
        rho = l[lei][0][0]
        cos = np.cos(theta)
        sin = np.sin(theta)
        a = cos  # listing fix: a, b, x0, y0 are used below but never set
        b = sin  # listing fix
        x0 = a*rho  # listing fix
        y0 = b*rho  # listing fix
        if (0<=cos<=0.707 and 0.707<sin<=1):
            if (linelist[0] == 1):
                x1,y1,x2,y2 = lgcore_HoughLineCalculation(cos,sin,theta,rho)  # listing fix: `sin` argument was missing
                cv2.line(origin,(x1,y1),(x2,y2),
                (255,0,0),1)
            if (cos < yaw_r[0]):
                yaw_r[0] = cos
                yaw_r[1] = theta
                yaw_r[2] = rho
                yaw_r[3] = cos
                yaw_r[4] = sin
                yaw_r[5] = 2
                yaw_r[6] = 1.57 - theta
        if (-0.707<=cos<=0 and 0.707<sin<=1):
            if (linelist[1] == 1):
                x1,y1,x2,y2 = lgcore_HoughLineCalculation(cos,sin,theta,rho)  # listing fix: `sin` argument was missing
                cv2.line(origin,(x1,y1),(x2,y2),
                (255,255,255),2)
            if (0 - cos < yaw_l[0]):
                yaw_r[0] = 0 - cos
                yaw_r[1] = theta
                yaw_r[2] = rho
                yaw_r[3] = cos
                yaw_r[4] = sin
                yaw_r[5] = 1
                yaw_r[6] = theta - 1.57
        if (0<=cos<=0.707 and -1<=sin<-0.707):
            if (linelist[2] == 1):
                x1,y1,x2,y2 = lgcore_HoughLineCalculation(cos,sin,theta,rho)  # listing fix: `sin` argument was missing
                cv2.line(origin,(x1,y1),(x2,y2),
                (0,255,0),1)
            if (cos < yaw_l[0]):
                yaw_r[0] = cos
                yaw_r[1] = theta
                yaw_r[2] = rho
                yaw_r[3] = cos
                yaw_r[4] = sin
                yaw_r[5] = 1
                yaw_r[6] = theta - 4.71
        if (0.707 < cos <= 1 and -0.707 <= sin <= 0):
            x1 = int(x0 + 100000*(-b))
            y1 = int(y0 + 100000*(a))
            x2 = int(x0 - 100000*(-b))
            y2 = int(y0 - 100000*(a))
            if (linelist[3] == 1):
                cv2.line(origin ,(x1 ,y1) ,(x2 ,y2) ,
                    (255,255,255),1)
            if (cos > ytransl[0]):
                ytransl[0] = cos
                x1 = rho*np.cos(theta - 4.71)
                x1 = int(x1)
                ytransl[1] = (x1,0)
                x2 = x1+r*np.tan(theta - 4.71)
                x2 = int(x2)
                ytransl[2] = (x2,r)
                xm = int((x1+x2)/2)
                ym = int(r/2)
                ytransl[3] = (xm,ym)
                ytransl[4] = rho
                ytransl[5] = theta
        if (0.707 < cos <= 1 and 0 <= sin <= 0.707):
            x1 = int(x0 + 100000*(-b))
            y1 = int(y0 + 100000*(a))
            x2 = int(x0 - 100000*(-b))
            y2 = int(y0 - 100000*(a))
            if (linelist[4] == 1):
                cv2.line(origin ,(x1 ,y1) ,(x2 ,y2) ,
                    (255,255,255),1)
            if (cos > ytransl[0]):
                ytransl[0] = cos
                x1 = rho*np.cos(theta)
                x1 = int(x1)
                ytransl[1] = (x1,0)
                x2 = x1-r*np.tan(theta)
                print("x2",x2)
                x2 = int(x2)
                ytransl[2] = (x2,r)
                xm = int((x1+x2)/2)
                ym = int(r/2)
                ytransl[3] = (xm,ym)
                ytransl[4] = rho
                ytransl[5] = theta
        if (-1 <= cos < -0.707 and 0 <= sin <= 0.707):
            x1 = int(x0 + 100000*(-b))
            y1 = int(y0 + 100000*(a))
            x2 = int(x0 - 100000*(-b))
            y2 = int(y0 - 100000*(a))
            if (linelist[5] == 1):
                cv2.line(origin ,(x1 ,y1),(x2 ,y2),
                         (255,255,255),1)
            if (cos > ytransl[0]):
                ytransl[0] = cos
                x1 = rho/np.cos(theta - 1.57)
                x1 = int(x1)
                ytransl[1] = (x1,0)
                x2 = x1+r/np.cos(theta - 1.57)
                x2 = int(x2)
                ytransl[2] = (x2,r)
                xm = int((x1+x2)/2)
                ym = int(r/2)
                ytransl[3] = (xm,ym)
                ytransl[4] = rho
                ytransl[5] = theta

    yaw = []
    if yaw_l[0] < yaw_r[0]:
        yaw = yaw_l
    else:
        yaw = yaw_r

    return yaw


def reference_draw(origin ,m,n,yaw):
    y_m = int(m/2)
    x_m = int(n/2)
    circle_rho = int(n/6)
    y_increment = x_m * np.tan(yaw[6])
    rho_x_increment = circle_rho * np.cos(yaw[6])
    rho_y_increment = circle_rho * np.sin(yaw[6])
    cv2.line(origin ,(0 ,y_m),(n,y_m),(255,255,255),1)
    font = cv2.FONT_HERSHEY_SIMPLEX
    text_rad = str(round(yaw[6],3))+" rad"  # listing fix: typeset quotes ” ” made ASCII
    deg = yaw[6] * 180 / 3.14
    text_deg = str(round(deg,1))+" deg"  # listing fix: typeset quotes ” ” made ASCII
    if yaw[5] == 2:
        x_ref_1 = int(x_m - rho_x_increment)
        y_ref_1 = int(y_m + rho_y_increment)
        y_ref_2 = int(y_m - y_increment)
        cv2.line(origin ,(x_ref_1 ,y_ref_1),(n,y_ref_2),
                 (0,255,255),1)
        cv2.putText(origin , text_rad ,
                    (x_m - circle_rho - 150, y_m + 25), font , 1,
                    (0, 255, 0), 2,int(False))  # listing fix: lineType False -> int(False); OpenCV 4 refuses a bool
        cv2.putText(origin , text_deg ,
                    (x_m + circle_rho , y_m), font , 1, (0, 255, 0),
                    2,int(False))  # listing fix: lineType False -> int(False); OpenCV 4 refuses a bool
    else:
        y_ref_1 = int(y_m - y_increment)
        y_ref_2 = int(y_m + rho_y_increment)
        x_ref_2 = int(x_m + rho_x_increment)
        cv2.line(origin ,(0,y_ref_1),(x_ref_2 ,y_ref_2),
                 (0,255,255),1)
    cv2.circle(origin ,(x_m,y_m),circle_rho ,(255,255,255),1)
    cv2.line(origin ,(x_m,0),(x_m, m),(255,255,255),1)
    w = int(n/2)-5
    # ad = int(m/2)
    direction = yaw[5]
    if direction is 1:# left
        arrow = np.array([[[125,y_m-22], [125,y_m],[27,y_m],  # listing fix: a `[` was missing
                        [27,y_m-81],[5,y_m-81],[38,y_m-124],
                        [71,y_m-81],[49,y_m-81],[49,y_m-22]]],
                        dtype = np.int32)
    elif direction is 2:# right
        arrow = np.array([[[n-125,y_m-22], [n-125,y_m],  # listing fix: a `[` was missing
                        [n-27,y_m],[n-27,y_m-81],[n-5,y_m-81],
                        [n-38,y_m-124],[n-71,y_m-81],[n-49,y_m-81],
                        [n-49,y_m-22]]], dtype = np.int32)
    elif direction is 3:#up
        arrow = np.array([[[w,10], [w-33,35],  # listing fix: a `[` was missing
                        [w-11,35], [w-11,75],[w+11,75],
                        [w+11,35], [w+33,35]]], dtype = np.int32)
    else:#down
        arrow = np.array([[[w,m-10], [w-33,m-35],  # listing fix: a `[` was missing
                        [w-11,m-35], [w-11,m-75],[w+11,m-75],
                        [w+11,m-35],[w+33,m-35]]], dtype = np.int32)
    cv2.fillPoly(origin , arrow , (0,255,0))

    # if (imshow == 1):
    cv2.imshow("3 line ", origin)


def arrow_define(m,n, direction):
    # Not called by the listing (reference_draw builds its own arrows);
    # `ad` and `w` are undefined here, so calling it raises NameError.
    if direction is 1:# left
        arrow = np.array([[ [10, ad], [35, ad+33], [35, ad+11],
            [75, ad+11], [75, ad-11], [35, ad-11],
            [35, ad-33]]], dtype = np.int32)
    elif direction is 2:# right
        arrow = np.array([[ [n-10, ad], [n-35, ad+33],
            [n-35, ad+11], [n-75, ad+11], [n-75, ad-11],
            [n-35, ad-11], [n-35, ad-33]]], dtype = np.int32)
    elif direction is 3:# up
        arrow = np.array([[ [w, 10], [w-33, 35],
            [w-11, 35], [w-11, 75], [w+11, 75],
            [w+11, 35], [w+33, 35]]], dtype = np.int32)
    else:
        arrow = np.array([[ [w, m-10], [w-33, m-35],
            [w-11, m-35], [w-11, m-75], [w+11, m-75],
            [w+11, m-35], [w+33, m-35]]], dtype = np.int32)
    return arrow


def LabelDetect(HSVframe, grayframe, chans, mask,
               dilate_kernel, shadow_kernel, imshow = 1):
    closed = cv2.morphologyEx(grayframe, cv2.MORPH_CLOSE,
                              shadow_kernel)
    removeshadow = cv2.subtract(closed, chans[2])
    removeshadowcut = cv2.bitwise_and(removeshadow,
                                       removeshadow, mask = mask)
    equal_imgcut = cv2.equalizeHist(removeshadowcut)
    ll = 47
    blur = cv2.GaussianBlur(equal_imgcut, (ll, ll), 0)
    T1 = mahotas.thresholding.otsu(blur)
    thresh = blur.copy()
    thresh[thresh > T1] = 255
    thresh[thresh < 255] = 0
    label11 = cv2.bitwise_and(equal_imgcut, equal_imgcut,
                              mask = thresh)
    (lcnts, _) = cv2.findContours(thresh.copy(),  # listing fix: OpenCV 4 returns (contours, hierarchy), OpenCV 3 (image, contours, hierarchy)
                                     cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)#SIMPLE

    if imshow == 1:
        # The driver passes imshow = 0: valveframe, dilatednot and opened
        # are not defined in this function.
        cv2.imshow("1 valveframe", valveframe)
        cv2.imshow("2 Dilate Inverse", dilatednot)
        cv2.imshow("3 Close operation", closed)
        cv2.imshow("4 Open operation", opened)
        cv2.imshow("4 OpenCV subtract", removeshadow)
        cv2.imshow("5 removecut", removeshadowcut)
        cv2.imshow("6 clahe cut", equal_imgcut)
        cv2.imshow("7 GaussianBlur", blur)
        cv2.imshow("8 Ostu's thresh", thresh)
        cv2.imshow("9 label11", label11)
        cv2.imshow("10 label segmentation", label11)

    return lcnts

# ------------------------------------------------------------ END LISTING --
# The driver below is not in the thesis: its main loop is not printed.

# The listing passes both kernels in but never gives their sizes. The thesis
# calls the closing's element "quite small"; 11x11 is the rovvision label
# stage's closing kernel at 720 rows. dilate_kernel is not used by LabelDetect.
SHADOW_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (11, 11))
DILATE_KERNEL = cv2.getStructuringElement(cv2.MORPH_RECT, (11, 11))


def process_frame(frame, linelist, failures):
    """The listing's per-frame chain; returns False if any stage raised."""
    ok = True
    try:
        chans, grayframe, r, c = image_preprocessing(frame)
        mask = label_remove_ll(chans, r, c, imshow=0)
        lines = dual_canny_hough(chans, mask, imshow=0)
    except Exception as e:  # nothing later can run on this frame
        failures[f"preprocess/mask/hough: {type(e).__name__}"] += 1
        return False
    try:
        # lineclass(None) raises TypeError on a frame without Hough lines.
        l = lineclass(lines)
        yaw = lgcore(l, frame, r, c, imshow=0, linelist=linelist)
        reference_draw(frame, r, c, yaw)
    except Exception as e:
        failures[f"lines: {type(e).__name__}: {e}"[:120]] += 1
        ok = False
    try:
        LabelDetect(None, grayframe, chans, mask,
                    DILATE_KERNEL, SHADOW_KERNEL, imshow=0)
    except Exception as e:
        failures[f"labels: {type(e).__name__}: {e}"[:120]] += 1
        ok = False
    return ok


def open_video(path):
    cap = cv2.VideoCapture(path)
    if not cap.isOpened():
        sys.exit(f"thesis_listing: cannot open {path}")
    return cap


def main():
    ap = argparse.ArgumentParser(
        description="Run the thesis's appendix listing on a video, headless, "
        "and print one JSON line of timings.")
    ap.add_argument("video")
    ap.add_argument("--frames", type=int, default=0,
                    help="process at most N frames (default: all)")
    ap.add_argument("--threads", type=int, default=1,
                    help="cv2.setNumThreads (default 1; 0 = OpenCV's own "
                    "default); FFmpeg's decoding threads are not set by it")
    ap.add_argument("--draw-lines", action="store_true",
                    help="pass lgcore linelist = [1]*10 (draw every classified "
                    "line); the listing's default draws none")
    ap.add_argument("--save-frame", metavar="PNG",
                    help="write the last annotated frame (after timing)")
    args = ap.parse_args()

    cv2.setNumThreads(args.threads)
    limit = args.frames if args.frames > 0 else None

    # Pass 1: decoding alone.
    cap = open_video(args.video)
    n_dec = 0
    t0 = time.perf_counter()
    while limit is None or n_dec < limit:
        ok, frame = cap.read()
        if not ok:
            break
        n_dec += 1
    decode_s = time.perf_counter() - t0
    cap.release()

    # Pass 2: decode and run the listing's chain on every frame.
    linelist = [1] * 10 if args.draw_lines else [0] * 10
    from collections import Counter
    failures = Counter()
    failed = 0
    n = 0
    last = None
    cap = open_video(args.video)
    with open(os.devnull, "w") as devnull, contextlib.redirect_stdout(devnull):
        # (the listing prints "x2 ..." for class-5 lines: kept, sent to /dev/null)
        w0, c0 = time.perf_counter(), time.process_time()
        while limit is None or n < limit:
            ok, frame = cap.read()
            if not ok:
                break
            if not process_frame(frame, linelist, failures):
                failed += 1
            n += 1
            last = frame
        wall_s = time.perf_counter() - w0
        cpu_s = time.process_time() - c0
    cap.release()

    if args.save_frame and last is not None:
        cv2.imwrite(args.save_frame, last)

    out = {
        "video": args.video,
        "frames": n,
        "wall_s": round(wall_s, 3),
        "cpu_s": round(cpu_s, 3),
        "fps": round(n / wall_s, 2) if wall_s > 0 else None,
        "decode_only_fps": round(n_dec / decode_s, 2) if decode_s > 0 else None,
        "failed_frames": failed,
        "failures": dict(failures),
        "threads": args.threads,
        "width": int(last.shape[1]) if last is not None else None,
        "height": int(last.shape[0]) if last is not None else None,
        "otsu": OTSU,
        "opencv": cv2.__version__,
        "python": sys.version.split()[0],
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
