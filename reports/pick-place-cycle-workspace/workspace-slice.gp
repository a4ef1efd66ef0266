# deltatune figure 'workspace-slice': cond J at z = -0.403 m (blank: unreachable)
# Data: workspace-slice.csv, columns (1-based): 1=x_m, 2=y_m, 3=cond_J, 4=trajectory_x_m, 5=trajectory_y_m
# Redraw in this folder: gnuplot workspace-slice.gp  (writes workspace-slice.png)
if (!exists("outfile")) outfile = "workspace-slice.png"
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 820,720 noenhanced font "Sans,10"
} else {
  set terminal png size 820,720 noenhanced
}
set output outfile
set datafile separator comma
set style fill solid 0.55 border -1

set title "cond J at z = -0.403 m (blank: unreachable)"
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel "x [m]"
set ylabel "y [m]"
set key top right box opaque samplen 2
set palette rgbformulae 33,13,10
set colorbox
set cblabel "cond J [-]"
set cbrange [1:20]
set autoscale y
set autoscale x
set size ratio -1
plot "workspace-slice.csv" skip 1 using 1:2:3 with points pt 5 ps 0.9407665505226481 lc palette notitle, \
     '' skip 1 using 4:5 with lines lw 2 dt 1 lc rgb "#000000" title "trajectory (x, y)"
set output
