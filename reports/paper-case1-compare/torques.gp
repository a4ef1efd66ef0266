# deltatune figure 'torques': Joint torques, paper-case1, scenario nominal
# Data: torques.csv, columns (1-based): 1=t_s, 2=NPD_tau1_Nm_mean, 3=NPD_tau1_Nm_min, 4=NPD_tau1_Nm_max, 5=NPD_tau2_Nm_mean, 6=NPD_tau2_Nm_min, 7=NPD_tau2_Nm_max, 8=NPD_tau3_Nm_mean, 9=NPD_tau3_Nm_min, 10=NPD_tau3_Nm_max, 11=PD-SMC_tau1_Nm_mean, 12=PD-SMC_tau1_Nm_min, 13=PD-SMC_tau1_Nm_max, 14=PD-SMC_tau2_Nm_mean, 15=PD-SMC_tau2_Nm_min, 16=PD-SMC_tau2_Nm_max, 17=PD-SMC_tau3_Nm_mean, 18=PD-SMC_tau3_Nm_min, 19=PD-SMC_tau3_Nm_max, 20=NPD-SMC_tau1_Nm_mean, 21=NPD-SMC_tau1_Nm_min, 22=NPD-SMC_tau1_Nm_max, 23=NPD-SMC_tau2_Nm_mean, 24=NPD-SMC_tau2_Nm_min, 25=NPD-SMC_tau2_Nm_max, 26=NPD-SMC_tau3_Nm_mean, 27=NPD-SMC_tau3_Nm_min, 28=NPD-SMC_tau3_Nm_max
# Redraw in this folder: gnuplot torques.gp  (writes torques.png)
if (!exists('outfile')) outfile = 'torques.png'
if (strstrt(GPVAL_TERMINALS, "pngcairo") > 0) {
  set terminal pngcairo size 900,1040 noenhanced font "Sans,10"
} else {
  set terminal png size 900,1040 noenhanced
}
set output outfile
set datafile separator comma
set style fill solid 0.55 border -1
set multiplot layout 3,1 title 'Joint torques, paper-case1, scenario nominal'

set title 'joint 1'
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel 't [s]'
set ylabel 'tau_1 [N m]'
set key outside right top box opaque samplen 2
unset colorbox
set yrange [-3.944:3.944]
set autoscale x
set format x "% h"
plot 'torques.csv' skip 1 using 1:3:4 with filledcurves fs transparent solid 0.2 noborder lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:3 with lines lw 0.5 dt 1 lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:4 with lines lw 0.5 dt 1 lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:12:13 with filledcurves fs transparent solid 0.2 noborder lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:12 with lines lw 0.5 dt 1 lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:13 with lines lw 0.5 dt 1 lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:21:22 with filledcurves fs transparent solid 0.2 noborder lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:21 with lines lw 0.5 dt 1 lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:22 with lines lw 0.5 dt 1 lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:2 with lines lw 1.2 dt 1 lc rgb '#1f77b4' title 'NPD', \
     '' skip 1 using 1:11 with lines lw 1.2 dt 1 lc rgb '#ff7f0e' title 'PD-SMC', \
     '' skip 1 using 1:20 with lines lw 1.2 dt 1 lc rgb '#2ca02c' title 'NPD-SMC', \
     3.4 with lines lw 1.5 dt 2 lc rgb '#d62728' title 'torque limit +-3.4 N m', \
     -3.4 with lines lw 1.5 dt 2 lc rgb '#d62728' title ''

set title 'joint 2'
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel 't [s]'
set ylabel 'tau_2 [N m]'
set key outside right top box opaque samplen 2
unset colorbox
set yrange [-3.944:3.944]
set autoscale x
set format x "% h"
plot 'torques.csv' skip 1 using 1:6:7 with filledcurves fs transparent solid 0.2 noborder lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:6 with lines lw 0.5 dt 1 lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:7 with lines lw 0.5 dt 1 lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:15:16 with filledcurves fs transparent solid 0.2 noborder lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:15 with lines lw 0.5 dt 1 lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:16 with lines lw 0.5 dt 1 lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:24:25 with filledcurves fs transparent solid 0.2 noborder lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:24 with lines lw 0.5 dt 1 lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:25 with lines lw 0.5 dt 1 lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:5 with lines lw 1.2 dt 1 lc rgb '#1f77b4' title 'NPD', \
     '' skip 1 using 1:14 with lines lw 1.2 dt 1 lc rgb '#ff7f0e' title 'PD-SMC', \
     '' skip 1 using 1:23 with lines lw 1.2 dt 1 lc rgb '#2ca02c' title 'NPD-SMC', \
     3.4 with lines lw 1.5 dt 2 lc rgb '#d62728' title 'torque limit +-3.4 N m', \
     -3.4 with lines lw 1.5 dt 2 lc rgb '#d62728' title ''

set title 'joint 3'
unset arrow
unset logscale
set size noratio
set xtics autofreq
set grid
unset bmargin
set boxwidth 0.6 relative
set xlabel 't [s]'
set ylabel 'tau_3 [N m]'
set key outside right top box opaque samplen 2
unset colorbox
set yrange [-3.944:3.944]
set autoscale x
set format x "% h"
plot 'torques.csv' skip 1 using 1:9:10 with filledcurves fs transparent solid 0.2 noborder lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:9 with lines lw 0.5 dt 1 lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:10 with lines lw 0.5 dt 1 lc rgb '#1f77b4' notitle, \
     '' skip 1 using 1:18:19 with filledcurves fs transparent solid 0.2 noborder lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:18 with lines lw 0.5 dt 1 lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:19 with lines lw 0.5 dt 1 lc rgb '#ff7f0e' notitle, \
     '' skip 1 using 1:27:28 with filledcurves fs transparent solid 0.2 noborder lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:27 with lines lw 0.5 dt 1 lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:28 with lines lw 0.5 dt 1 lc rgb '#2ca02c' notitle, \
     '' skip 1 using 1:8 with lines lw 1.2 dt 1 lc rgb '#1f77b4' title 'NPD', \
     '' skip 1 using 1:17 with lines lw 1.2 dt 1 lc rgb '#ff7f0e' title 'PD-SMC', \
     '' skip 1 using 1:26 with lines lw 1.2 dt 1 lc rgb '#2ca02c' title 'NPD-SMC', \
     3.4 with lines lw 1.5 dt 2 lc rgb '#d62728' title 'torque limit +-3.4 N m', \
     -3.4 with lines lw 1.5 dt 2 lc rgb '#d62728' title ''
unset multiplot
set output
