# deltatune figure 'workspace-levels': How far the plate can go from the axis, per height
# Data: workspace-levels.csv, columns (1-based): 1=z_m, 2=reach_radius_m, 3=good_radius_m
# Redraw in this folder: gnuplot workspace-levels.gp  (writes workspace-levels.png)
if (!exists("outfile")) outfile = "workspace-levels.png"
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 900,480 noenhanced font "Sans,10"
} else {
  set terminal png size 900,480 noenhanced
}
set output outfile
set datafile separator comma
set style fill solid 0.55 border -1

set title "How far the plate can go from the axis, per height"
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel "z [m]"
set ylabel "radius [m]"
set key top right box opaque samplen 2
unset colorbox
set autoscale y
set autoscale x
set arrow from -0.42, graph 0 to -0.42, graph 1 nohead lw 1.5 dt 2 lc rgb "#555555"
set arrow from -0.395, graph 0 to -0.395, graph 1 nohead lw 1.5 dt 2 lc rgb "#555555"
plot "workspace-levels.csv" skip 1 using 1:2 with lines lw 2 dt 1 lc rgb "#1f77b4" title "reachable", \
     '' skip 1 using 1:3 with lines lw 2 dt 1 lc rgb "#d62728" title "cond J <= 10", \
     NaN with lines lw 1.5 dt 2 lc rgb "#555555" title "trajectory z range", \
     NaN with lines lw 1.5 dt 2 lc rgb "#555555" title ""
set output
