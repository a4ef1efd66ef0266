# deltatune figure 'path_3d': End-effector path in 3D, paper-case1, scenario nominal
# Data: path_3d.csv, columns (1-based): 1=t_s, 2=desired_x_mm, 3=desired_y_mm, 4=desired_z_mm, 5=NPD_x_mm, 6=NPD_y_mm, 7=NPD_z_mm, 8=PD-SMC_x_mm, 9=PD-SMC_y_mm, 10=PD-SMC_z_mm, 11=NPD-SMC_x_mm, 12=NPD-SMC_y_mm, 13=NPD-SMC_z_mm
# Redraw in this folder: gnuplot path_3d.gp  (writes path_3d.png)
if (!exists('outfile')) outfile = 'path_3d.png'
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 900,560 noenhanced font "Sans,10"
} else {
  set terminal png size 900,560 noenhanced
}
set output outfile
set datafile separator comma
set style fill solid 0.55 border -1

set title 'End-effector path in 3D, paper-case1, scenario nominal'
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel 'x [mm]'
set ylabel 'y [mm]'
set key top left box opaque samplen 2
unset colorbox
set autoscale y
set autoscale x
set format x "% h"
set zlabel 'z [mm]' rotate parallel
set view 62, 32
set ticslevel 0
set view equal xyz
splot 'path_3d.csv' skip 1 using 5:6:7 with lines lw 1.5 dt 1 lc rgb '#1f77b4' title 'NPD (actual)', \
      '' skip 1 using 8:9:10 with lines lw 1.5 dt 1 lc rgb '#ff7f0e' title 'PD-SMC (actual)', \
      '' skip 1 using 11:12:13 with lines lw 1.5 dt 1 lc rgb '#2ca02c' title 'NPD-SMC (actual)', \
      '' skip 1 using 2:3:4 with lines lw 1.5 dt 2 lc rgb '#000000' title 'desired'
set output
